"""Bad input to every command is one line naming the file and the field, exit code 2.

Each case starts from one small, valid workspace (a hand-made two-frame dataset on the tiny
scene, a scene file, a motion, a truth and a run's ``track.csv``, calibration files), breaks
one thing and runs ``mitrack.cli.main``. It must return 2 and print exactly one line on
stderr (C libraries' output included: ``capfd``) that names the file (or option) and the
field, with no traceback; no input file may change and no file may appear (no output that
looks complete). Nothing here tracks or renders: every case fails while its inputs are
read. Add a case with every new command and file format.
"""

from __future__ import annotations

import hashlib
import shutil
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest

from mitrack.cli import main
from mitrack.io.colour import encode
from mitrack.io.files import write_png
from mitrack.io.toml import scenes_dir

DATASET = """\
[dataset]
name = "hand-made"
fps = 50.0
frames = 2
first_frame = 0
cameras = ["front", "side"]
image_size = [120, 90]
scene = "scenes/tiny-test.toml"
body = "scenes/bodies/reference-male.toml"

[initial_pose]
pelvis_vertical = 1.05

[[stage]]
name = "pelvis"
variables = ["pelvis_ap", "pelvis_lateral", "pelvis_vertical", "somersault", "tilt", "twist"]
"""

MOTION = "frame,time_s,pelvis_vertical_m,twist_deg\n0,0,1.0,0\n1,0.02,1.0,5\n"
TRUTH = "frame,time_s,pelvis_vertical_m,twist_deg\n0,0,1.0,0\n1,0.02,1.01,5\n2,0.04,1.02,10\n"
TRACK = ("frame,time_s,pelvis_vertical_m,twist_deg,score,flag,pelvis_vertical_se_m,twist_se_deg\n"
         "0,0,1.001,0.5,0.1,0,0.001,inf\n1,0.02,1.012,5.2,0.1,0,0.001,0.1\n"
         "2,0.04,1.018,9.7,0.1,0,0.001,0.1\n")  # fmt: skip
CALIB = """\
[cam1]
name = "cam1"
size = [120, 90]
matrix = [[150, 0, 59.5], [0, 150, 44.5], [0, 0, 1]]
distortions = [0.0, 0.0, 0.0, 0.0]
rotation = [1.20919958, 1.20919958, -1.20919958]
translation = [0, 1, 4.5]

[cam2]
name = "cam2"
size = [120, 90]
matrix = [[150, 0, 59.5], [0, 150, 44.5], [0, 0, 1]]
distortions = [0.0, 0.0, 0.0, 0.0]
rotation = [1.57079633, 0, 0]
translation = [0, 1, 4.5]
"""
CONTROL = "name,x,y,z\n" + "".join(f"p{i},{x},{y},{z}\n" for i, (x, y, z) in enumerate(np.ndindex(2, 2, 2)))
POINTS = "name,u,v\n" + "".join(f"p{i},{20 + 10 * i},{15 + 7 * i}\n" for i in range(8))
DLT = "cam1 " + " ".join(["1.5"] * 11) + "\n"
#: Files of the workspace, relative to its root.
FILES = {"ds/dataset.toml": DATASET, "motion.csv": MOTION, "truth.csv": TRUTH, "run/track.csv": TRACK,
         "run/run.json": '{"tracked": ["pelvis_vertical", "twist"]}', "Calib.toml": CALIB,
         "control.csv": CONTROL, "cam1.csv": POINTS, "cam2.csv": POINTS, "cams.dlt": DLT,
         "track.toml": "[track]\n"}  # fmt: skip


@pytest.fixture(scope="module")
def template(tmp_path_factory):
    root = tmp_path_factory.mktemp("bad-input")
    for rel, text in FILES.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)
    shutil.copy(scenes_dir() / "tiny-test.toml", root / "scene.toml")
    shutil.copy(scenes_dir() / "bodies" / "reference-male.toml", root / "body.toml")
    from mitrack.calibration.files import read_cameras, write_cameras

    write_cameras(read_cameras(root / "Calib.toml"), root / "cams.yml")  # OpenCV FileStorage YAML
    image = np.rint(encode(np.full((90, 120, 3), 0.18), "sRGB") * 255).astype(np.uint8)
    for cam in ("front", "side"):
        for f in (0, 1):
            write_png(root / "ds" / f"cam{cam}" / f"{f:04d}.png", image)
    return root


# ---------------------------------------------------------------------------- breaking things
def edit(rel, old, new):
    """A change of one file: ``old`` (must be there, first occurrence) -> ``new``."""

    def apply(w: Path):
        text = (w / rel).read_text()
        assert old in text, (rel, old)
        (w / rel).write_text(text.replace(old, new, 1))

    return apply


def write(rel, text):
    def apply(w: Path):
        (w / rel).write_text(text)

    return apply


def both(*changes):
    """Several changes, in order."""

    def apply(w: Path):
        for change in changes:
            change(w)

    return apply


def _png_chunk(data: bytes, kind: bytes) -> int:
    """Offset of the first chunk ``kind`` in PNG bytes."""
    pos = 8
    while data[pos + 4 : pos + 8] != kind:
        pos += 12 + struct.unpack(">I", data[pos : pos + 4])[0]
    return pos


def damage_png(how):
    """Break ``ds/camside/0001.png``: truncated, a wrong CRC, image data that does not
    inflate (CRC made right again), or a grey image."""

    def apply(w: Path):
        p = w / "ds" / "camside" / "0001.png"
        data = bytearray(p.read_bytes())
        if how == "truncated":
            p.write_bytes(bytes(data[: len(data) // 2]))
            return
        if how == "grey":
            write_png(p, np.full((90, 120), 100, np.uint8))
            return
        pos = _png_chunk(bytes(data), b"IDAT")
        length = struct.unpack(">I", data[pos : pos + 4])[0]
        for k in range(pos + 10, pos + 8 + length - 4):  # deflate blocks, not the zlib header
            data[k] ^= 0xA5
        if how == "data":
            crc = zlib.crc32(bytes(data[pos + 4 : pos + 8 + length]))
            data[pos + 8 + length : pos + 12 + length] = struct.pack(">I", crc)
        p.write_bytes(bytes(data))

    return apply


def nothing(w: Path):
    pass


SYNTH = ["synth", "--motion", "{w}/motion.csv", "--scene", "{w}/scene.toml", "--out", "{w}/out", "--spp", "1",
         "--frames", "0:2", "--allow-out-of-view", "--no-progress"]  # fmt: skip
TRACK_CMD = ["track", "{w}/ds", "--out", "{w}/out", "--no-progress"]
EVAL = ["evaluate", "{w}/run", "--truth", "{w}/truth.csv", "--json", "{w}/out.json"]
RENDER = ["render", "{w}/scene.toml", "--out", "{w}/out"]
CALIBRATE = ["calibrate", "--control", "{w}/control.csv", "--image", "cam1={w}/cam1.csv", "--size", "120x90",
             "--out", "{w}/out.toml", "--anneal-maxiter", "0"]  # fmt: skip
RECONSTRUCT = ["reconstruct", "--cameras", "{w}/Calib.toml", "--image", "cam1={w}/cam1.csv",
               "--image", "cam2={w}/cam2.csv", "--out", "{w}/out.csv"]  # fmt: skip

NAN_FOCAL = ("scene.toml", "matrix = [[150, 0, 59.5]", "matrix = [[nan, 0, 59.5]")

#: (id, command, change, extra arguments, what the one line must contain: a regex)
CASES = [
    # --- synth: scene, motion, bodies, options
    ("synth-scene-nan-focal", SYNTH, edit(*NAN_FOCAL), [],
     r"scene\.toml: camera\[0\]\.matrix\[0\]\[0\]: must be a finite number, got nan"),
    ("synth-scene-matrix-strings", SYNTH, edit("scene.toml", "[0, 150, 44.5]", '["0", "150", "44.5"]'), [],
     r"scene\.toml: camera\[0\]\.matrix\[1\]\[0\]: expected a number, got '0'"),
    ("synth-scene-no-matrix", SYNTH, edit("scene.toml", "matrix = [[150, 0, 59.5], [0, 150, 44.5], [0, 0, 1]]\n", ""),
     [], r"scene\.toml: camera\[0\]\.matrix: missing required key"),
    ("synth-scene-unknown-key", SYNTH, edit("scene.toml", "ambient = 0.02", "ambient = 0.02\nambiant = 1"), [],
     r"scene\.toml: environment\.ambiant: unknown key"),
    ("synth-scene-bool-power", SYNTH, edit("scene.toml", "power_w = 2000.0", "power_w = true"), [],
     r"scene\.toml: lamp\[0\]\.power_w: expected a number, got True"),
    ("synth-scene-inf-exposure", SYNTH, edit("scene.toml", "exposure = 0.5", "exposure = inf"), [],
     r"scene\.toml: camera\[0\]\.exposure: must be a finite number, got inf"),
    ("synth-scene-malformed", SYNTH, edit("scene.toml", "[scene]", "[scene"), [],
     r"scene\.toml: malformed TOML"),
    ("synth-scene-missing", SYNTH, nothing, ["--scene", "{w}/no-such.toml"],
     r"no-such\.toml: file does not exist"),
    ("synth-shipped-scene-missing", SYNTH, nothing, ["--scene", "scenes/no-such.toml"],
     r"scenes/no-such\.toml: file does not exist \(scenes/\.\.\. names the files shipped"),
    ("synth-motion-nan", SYNTH, write("motion.csv", MOTION.replace("1,0.02,1.0,5", "1,0.02,1.0,nan")), [],
     r"motion\.csv: row 3: twist_deg: must be a finite number, got 'nan'"),
    ("synth-motion-text", SYNTH, write("motion.csv", MOTION.replace("1,0.02,1.0,5", "1,0.02,high,5")), [],
     r"motion\.csv: row 3: pelvis_vertical_m: expected a number, got 'high'"),
    ("synth-motion-ragged", SYNTH, write("motion.csv", MOTION.replace("1,0.02,1.0,5", "1,0.02,1.0")), [],
     r"motion\.csv: line 3: 3 cells, the header has 4 columns"),
    ("synth-motion-frame-float", SYNTH, write("motion.csv", MOTION.replace("1,0.02", "1.5,0.02")), [],
     r"motion\.csv: row 3: frame: expected an integer, got '1\.5'"),
    ("synth-motion-unknown-column", SYNTH, write("motion.csv", MOTION.replace("twist_deg", "twirl_deg")), [],
     r"motion\.csv: column 'twirl_deg': unknown pose variable"),
    ("synth-motion-time-back", SYNTH, write("motion.csv", MOTION.replace("1,0.02", "1,-0.02")), [],
     r"motion\.csv: row 3: time_s -0\.02 is not after"),
    ("synth-motion-duplicate-column", SYNTH, write("motion.csv", MOTION.replace("twist_deg", "pelvis_vertical_m")),
     [], r"motion\.csv: header: column 'pelvis_vertical_m' appears twice"),
    ("synth-motion-frame-gap", SYNTH, write("motion.csv", MOTION.replace("\n1,0.02", "\n3,0.02")), ["--frames", ":"],
     r"--motion .*motion\.csv: frame: frame numbers must be consecutive, 0 is followed by 3"),
    ("synth-scene-skew", SYNTH, edit("scene.toml", "[[150, 0, 59.5]", "[[150, 2, 59.5]"), [],
     r"scene\.toml: camera\[0\]\.matrix: Mitsuba needs square pixels without skew"),
    ("synth-body-text-mass", SYNTH, edit("body.toml", "mass = 8.3415", 'mass = "8.3415"'),
     ["--body-truth", "{w}/body.toml"], r"body\.toml: segment\[0\]\.mass: expected a number, got '8\.3415'"),
    ("synth-spp-zero", SYNTH, nothing, ["--spp", "0"], r"--spp: must be an integer >= 1, got 0"),
    ("synth-scale-nan", SYNTH, nothing, ["--scale", "nan"], r"--scale: must be in \(0, 4\], got nan"),
    ("synth-frames-text", SYNTH, nothing, ["--frames", "a:b"], r"--frames 'a:b': expected FIRST:STOP"),
    # --- track: dataset, images, config (all before any tracking)
    ("track-no-dataset-toml", TRACK_CMD, lambda w: (w / "ds" / "dataset.toml").unlink(), [],
     r"ds/dataset\.toml: missing: .* is not a complete dataset"),
    ("track-dataset-malformed", TRACK_CMD, edit("ds/dataset.toml", "fps = 50.0", "fps = "), [],
     r"dataset\.toml: malformed TOML"),
    ("track-dataset-fps-nan", TRACK_CMD, edit("ds/dataset.toml", "fps = 50.0", "fps = nan"), [],
     r"dataset\.toml: dataset\.fps: must be a finite number, got nan"),
    ("track-dataset-fps-text", TRACK_CMD, edit("ds/dataset.toml", "fps = 50.0", 'fps = "50"'), [],
     r"dataset\.toml: dataset\.fps: expected a number, got '50'"),
    ("track-dataset-frames-bool", TRACK_CMD, edit("ds/dataset.toml", "frames = 2", "frames = true"), [],
     r"dataset\.toml: dataset\.frames: expected an integer, got True"),
    ("track-dataset-size-bool", TRACK_CMD, edit("ds/dataset.toml", "[120, 90]", "[true, 90]"), [],
     r"dataset\.toml: dataset\.image_size: expected \[width, height\]"),
    ("track-dataset-camera-not-in-scene", TRACK_CMD, edit("ds/dataset.toml", '"side"]', '"back"]'), [],
     r"dataset\.toml: dataset\.cameras: camera 'back' is not in the scene .*tiny-test\.toml"),
    ("track-dataset-shading-body-missing", TRACK_CMD,
     edit("ds/dataset.toml", 'body = "scenes', 'shading_body = "../none.toml"\nbody = "scenes'), [],
     r"dataset\.toml: dataset\.shading_body: .*none\.toml: file does not exist"),
    ("track-dataset-shading-body-other-variables", TRACK_CMD, both(
        edit("body.toml", 'name = "twist"', 'name = "turn"'),
        edit("ds/dataset.toml", 'body = "scenes', 'shading_body = "../body.toml"\nbody = "scenes')), [],
     r"dataset\.toml: dataset\.shading_body: .*body\.toml: its variables differ from the tracking body's"),
    ("track-dataset-pose-nan", TRACK_CMD, edit("ds/dataset.toml", "pelvis_vertical = 1.05", "pelvis_vertical = nan"),
     [], r"dataset\.toml: initial_pose\.pelvis_vertical: must be a finite number, got nan"),
    ("track-dataset-stage-variable", TRACK_CMD, edit("ds/dataset.toml", '"twist"]', '"twirl"]'), [],
     r"dataset\.toml: stage\[0\]\.variables: unknown pose variable 'twirl'"),
    ("track-dataset-scene-missing", TRACK_CMD, edit("ds/dataset.toml", "scenes/tiny-test.toml", "tiny.toml"), [],
     r"ds/tiny\.toml: file does not exist"),
    ("track-dataset-local-scene-nan", TRACK_CMD,
     lambda w: (edit(*NAN_FOCAL)(w), edit("ds/dataset.toml", "scenes/tiny-test.toml", "../scene.toml")(w)), [],
     r"scene\.toml: camera\[0\]\.matrix\[0\]\[0\]: must be a finite number, got nan"),
    ("track-image-truncated", TRACK_CMD, damage_png("truncated"), [], r"camside/0001\.png: truncated PNG"),
    ("track-image-crc", TRACK_CMD, damage_png("crc"), [],
     r"camside/0001\.png: damaged PNG \('IDAT' chunk fails its CRC check\)"),
    ("track-image-data", TRACK_CMD, damage_png("data"), [], r"camside/0001\.png: damaged PNG image data"),
    ("track-image-grey", TRACK_CMD, damage_png("grey"), [],
     r"camside/0001\.png: one-channel \(grey\) image; mitrack needs RGB"),
    ("track-image-size", TRACK_CMD, lambda w: write_png(w / "ds/camfront/0000.png", np.zeros((45, 60, 3), np.uint8)),
     [], r"camfront/0000\.png: image is 60x45, dataset\.toml says 120x90"),
    ("track-image-missing", TRACK_CMD, lambda w: (w / "ds/camfront/0001.png").unlink(), [],
     r"camfront/0001\.png: image missing \(frame 1, camera 'front'\)"),
    ("track-config-stage", TRACK_CMD, write("track.toml", '[[stage]]\nname = "p"\nvariables = ["twirl"]\n'),
     ["--config", "{w}/track.toml"], r"track\.toml: stage\[0\]\.variables: unknown pose variable 'twirl'"),
    ("track-config-unknown-key", TRACK_CMD, write("track.toml", "[track]\nspeed = 1\n"),
     ["--config", "{w}/track.toml"], r"track\.toml: track\.speed"),
    ("track-config-old-flat-key", TRACK_CMD, write("track.toml", "[track]\nspp = 8\n"),
     ["--config", "{w}/track.toml"], r"track\.toml: track\.spp: moved to \[track\.render\] spp"),
    ("track-config-fd-variable", TRACK_CMD, write("track.toml", '[track.fd]\nvariables = ["pelvis_heigth"]\n'),
     ["--config", "{w}/track.toml"], r"track\.toml: track\.fd\.variables: unknown pose variable 'pelvis_heigth'"),
    ("track-config-scale-half-pixels", TRACK_CMD, write("track.toml", "[track.coarse]\nscale = 0.25\n"),
     ["--config", "{w}/track.toml"],
     r"ds/dataset\.toml: track\.coarse\.scale = 0\.25 scales camera 'front'.s 120x90 images to 30 x 22\.5 px"),
    ("track-config-out-of-range", TRACK_CMD, write("track.toml", "[track.fine]\niterations = -1\n"),
     ["--config", "{w}/track.toml"], r"track\.toml: track\.fine\.iterations: must be >= 0, got -1"),
    ("track-config-malformed", TRACK_CMD, write("track.toml", "[track\n"), ["--config", "{w}/track.toml"],
     r"track\.toml: malformed TOML"),
    # --- evaluate: truth and track tables
    ("evaluate-truth-nan", EVAL, write("truth.csv", TRUTH.replace("1.01,5", "nan,5")), [],
     r"truth\.csv: row 3: pelvis_vertical_m: must be a finite number, got 'nan'"),
    ("evaluate-truth-text", EVAL, write("truth.csv", TRUTH.replace("1.01,5", "1.01,five")), [],
     r"truth\.csv: row 3: twist_deg: expected a number, got 'five'"),
    ("evaluate-track-nan", EVAL, write("run/track.csv", TRACK.replace("1.012,5.2", "1.012,nan")), [],
     r"track\.csv: row 3: twist_deg: must be a finite number, got 'nan'"),
    ("evaluate-track-empty-cell", EVAL, write("run/track.csv", TRACK.replace("1.012,5.2", "1.012,")), [],
     r"track\.csv: row 3: twist_deg: expected a number, got ''"),
    ("evaluate-truth-fewer-frames", EVAL, write("truth.csv", TRUTH.rsplit("2,0.04", 1)[0]), [],
     r"track\.csv: frame: 3 frames, .*truth\.csv has 2 \(frames 2 only in .*\); --common-frames"),
    ("evaluate-truth-other-times", EVAL, write("truth.csv", TRUTH.replace("0.02,", "0.025,").replace("0.04,", "0.05,")),
     [], r"track\.csv: row 3: time_s 0\.02 of frame 1 does not match .*truth\.csv \(0\.025"),
    ("evaluate-truth-no-frame-column", EVAL, write("truth.csv", TRUTH.replace("frame,", "fr,")), [],
     r"truth\.csv: missing column 'frame'"),
    ("evaluate-track-frame-float", EVAL, write("run/track.csv", TRACK.replace("\n1,0.02", "\n1.0,0.02")), [],
     r"track\.csv: row 3: frame: expected an integer, got '1\.0'"),
    ("evaluate-truth-missing", EVAL, lambda w: (w / "truth.csv").unlink(), [], r"truth\.csv: file does not exist"),
    ("evaluate-run-json", EVAL, write("run/run.json", "{tracked"), [], r"run\.json: malformed JSON"),
    ("evaluate-variable-missing", EVAL, write("truth.csv", TRUTH.replace("twist_deg", "tilt_deg")), [],
     r"track\.csv: variable 'twist' missing here or in .*truth\.csv"),
    ("evaluate-json-in-a-file", EVAL, nothing, ["--json", "{w}/truth.csv/out.json"],
     r"mitrack evaluate: error: .*truth\.csv: cannot read or write it \(File exists\)"),
    # --- render: scene, body, pose
    ("render-scene-nan-focal", RENDER, edit(*NAN_FOCAL), [],
     r"scene\.toml: camera\[0\]\.matrix\[0\]\[0\]: must be a finite number, got nan"),
    ("render-scene-bad-size", RENDER, edit("scene.toml", "size = [120, 90]", "size = [120.5, 90]"), [],
     r"scene\.toml: camera\[0\]\.size: expected integer pixels"),
    ("render-pose-nan", RENDER, write("motion.csv", MOTION.replace("0,0,1.0,0", "0,0,nan,0")),
     ["--pose", "{w}/motion.csv"], r"motion\.csv: row 2: pelvis_vertical_m: must be a finite number"),
    ("render-pose-row", RENDER, nothing, ["--pose", "{w}/motion.csv", "--row", "5"],
     r"motion\.csv: --row 5 out of range \(0\.\.1\)"),
    ("render-body-nan", RENDER, edit("body.toml", "mass = 8.3415", "mass = nan"), ["--body", "{w}/body.toml"],
     r"body\.toml: segment\[0\]\.mass: must be a finite number, got nan"),
    ("render-target-pattern", RENDER, nothing, ["--target", "{w}/ds/cam{cam}/0000.png"],
     r"--target '.*cam\{cam\}/0000\.png': only \{camera\} may appear"),
    ("render-target-grey", RENDER, damage_png("grey"), ["--target", "{w}/ds/cam{camera}/0001.png"],
     r"camside/0001\.png: one-channel \(grey\) image"),
    ("render-target-missing", RENDER, nothing, ["--target", "{w}/ds/cam{camera}/0009.png"],
     r"camfront/0009\.png: image file does not exist"),
    ("render-scale-zero", RENDER, nothing, ["--scale", "0"], r"--scale: must be in \(0, 4\], got 0\.0"),
    # --- calibrate: control and image points
    ("calibrate-control-nan", CALIBRATE, write("control.csv", CONTROL.replace("p1,0,0,1", "p1,0,0,nan")), [],
     r"control\.csv: line 3: point 'p1': z: must be a finite number, got 'nan'"),
    ("calibrate-control-duplicate", CALIBRATE, write("control.csv", CONTROL.replace("p1,", "p0,")), [],
     r"control\.csv: line 3: point 'p0' appears twice"),
    ("calibrate-image-text", CALIBRATE, write("cam1.csv", POINTS.replace("p2,40", "p2,forty")), [],
     r"cam1\.csv: line 4: point 'p2': u: expected a number, got 'forty'"),
    ("calibrate-image-outside", CALIBRATE, write("cam1.csv", POINTS.replace("p2,40", "p2,400")), [],
     r"cam1\.csv: line 4: point 'p2' at \(400, 29\) px is outside the 120x90 image"),
    ("calibrate-collinear", CALIBRATE,
     write("control.csv", "name,x,y,z\n" + "".join(f"p{i},{0.1 * i},{0.2 * i},{0.05 * i}\n" for i in range(8))),
     [], r"cam1\.csv: camera 'cam1': calibration failed: control points are collinear"),
    ("calibrate-size", CALIBRATE, nothing, ["--size", "120by90"], r"--size: expected WIDTHxHEIGHT"),
    # --- reconstruct: camera files and points
    ("reconstruct-calib-nan", RECONSTRUCT, edit("Calib.toml", "[[150, 0, 59.5]", "[[nan, 0, 59.5]"), [],
     r"Calib\.toml: cam1\.matrix\[0\]\[0\]: must be a finite number, got nan"),
    ("reconstruct-calib-strings", RECONSTRUCT, edit("Calib.toml", "[0, 0, 1]]", '["0", "0", "1"]]'), [],
     r"Calib\.toml: cam1\.matrix\[2\]\[0\]: expected a number, got '0'"),
    ("reconstruct-calib-no-matrix", RECONSTRUCT,
     edit("Calib.toml", "matrix = [[150, 0, 59.5], [0, 150, 44.5], [0, 0, 1]]\n", ""), [],
     r"Calib\.toml: cam1\.matrix: missing required key"),
    ("reconstruct-calib-not-a-table", RECONSTRUCT, edit("Calib.toml", "[cam1]", "version = 2\n[cam1]"), [],
     r"Calib\.toml: version: expected a camera table or \[metadata\], got 2"),
    ("reconstruct-yaml-nan", RECONSTRUCT, edit("cams.yml", "data: [ 150., 0., 59.5", "data: [ .Nan, 0., 59.5"),
     ["--cameras", "{w}/cams.yml"], r"cams\.yml: K_cam1: must hold finite numbers, got nan"),
    ("reconstruct-yaml-text", RECONSTRUCT, edit("cams.yml", "data: [ 150., 0., 59.5", 'data: [ "f", 0., 59.5'),
     ["--cameras", "{w}/cams.yml"], r"cams\.yml: K_cam1: expected an opencv-matrix of numbers"),
    ("reconstruct-yaml-width", RECONSTRUCT, edit("cams.yml", "W_cam1: 120", "W_cam1: wide"),
     ["--cameras", "{w}/cams.yml"], r"cams\.yml: W_cam1: expected a number of pixels, got 'wide'"),
    ("reconstruct-dlt-text", RECONSTRUCT, write("cams.dlt", DLT.replace("1.5\n", "x\n")),
     ["--cameras", "{w}/cams.dlt", "--size", "120x90"], r"cams\.dlt: line 1: L11: expected a number, got 'x'"),
    ("reconstruct-points-frame", RECONSTRUCT, write("cam2.csv", "frame," + POINTS.replace("\np", "\n0.5,p")), [],
     r"cam2\.csv: line 2: frame: expected an integer, got '0\.5'"),
    ("reconstruct-no-common-point", RECONSTRUCT, write("cam2.csv", POINTS.replace("\np", "\nq")), [],
     r"--image: no point could be triangulated \(16 point\(s\) seen in 1 view"),
    ("reconstruct-unknown-camera", RECONSTRUCT, nothing, ["--image", "cam3={w}/cam2.csv"],
     r"--image cam3=.*cam2\.csv: no camera 'cam3' in .*Calib\.toml"),
]  # fmt: skip


def _hashes(root: Path) -> dict:
    return {p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}  # fmt: skip


def _argv(w: Path, command, extra) -> list[str]:
    """The command with ``extra`` options replacing (or added to) its own."""
    argv = [a.replace("{w}", str(w)) for a in command]
    extra = [a.replace("{w}", str(w)) for a in extra]
    i = 0
    while i < len(extra):
        opt = extra[i]
        takes_value = i + 1 < len(extra) and not extra[i + 1].startswith("--")
        value = extra[i + 1] if takes_value else None
        if opt in argv and opt != "--image":
            j = argv.index(opt)
            if value is not None:
                argv[j + 1] = value
        else:
            argv += [opt] + ([value] if value is not None else [])
        i += 2 if takes_value else 1
    return argv


@pytest.mark.parametrize("case_id,command,change,extra,match", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_exit_2(template, tmp_path, capfd, mi, case_id, command, change, extra, match):
    import re

    w = tmp_path / "w"
    shutil.copytree(template, w)
    change(w)
    before = _hashes(w)
    capfd.readouterr()
    rc = main(_argv(w, command, extra))
    out, err = capfd.readouterr()
    lines = err.strip().splitlines()
    assert rc == 2, (rc, err)
    assert len(lines) == 1, err
    assert "Traceback" not in err and lines[0].startswith(f"mitrack {command[0]}: error: "), err
    assert re.search(match, lines[0]), lines[0]
    assert _hashes(w) == before, "an input changed or an output appeared"


def test_there_are_enough_cases_for_every_command():
    per_command = {}
    for case in CASES:
        per_command[case[1][0]] = per_command.get(case[1][0], 0) + 1
    assert len(CASES) >= 40
    assert set(per_command) == {"synth", "track", "evaluate", "render", "calibrate", "reconstruct"}


def test_common_frames_compares_and_says_how_many(template, tmp_path, capfd):
    w = tmp_path / "w"
    shutil.copytree(template, w)
    (w / "truth.csv").write_text(TRUTH.rsplit("2,0.04", 1)[0])
    rc = main(_argv(w, EVAL, ["--common-frames"]))
    out, err = capfd.readouterr()
    assert rc == 0, err
    assert "compared 2 frames in common (track 3, truth 2)" in out
    import json

    result = json.loads((w / "out.json").read_text())
    assert result["frames"] == 2 and result["frames_in"] == {"track": 3, "truth": 2}
    assert result["variables"]["pelvis_vertical"]["max_error"] == pytest.approx(2.0)  # mm, frame 1
