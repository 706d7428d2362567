import re

import numpy as np
import pytest

from mitrack.body.model import default_body_path, load_body
from mitrack.io.toml import InputError

REQUIRED = [
    "pelvis_ap", "pelvis_lateral", "pelvis_vertical", "somersault", "tilt", "twist",
    "l_arm_abduction", "r_arm_abduction", "l_arm_elevation", "r_arm_elevation",
    "l_forearm_elevation", "r_forearm_elevation", "l_thigh_elevation", "r_thigh_elevation",
    "l_thigh_abduction", "r_thigh_abduction", "l_calf_elevation", "r_calf_elevation",
]  # fmt: skip


def test_default_body_structure():
    body = load_body(default_body_path())
    assert len(body.segments) == 18
    assert len(body.ellipsoids) == 33
    per_segment = np.bincount([e.segment for e in body.ellipsoids], minlength=18)
    assert per_segment.min() >= 1 and per_segment.max() <= 4
    v = body.variables
    assert len(v) == 57
    assert v.names[:6] == REQUIRED[:6]
    assert sum(x.kind == "joint" for x in v) == 51
    for name in REQUIRED:
        assert name in v
    assert 50 < body.mass < 70  # kg, yeadon's male1 subject: 58.1 kg


def test_smooth_body_shares_the_skeleton():
    a, b = load_body(default_body_path()), load_body(default_body_path(smooth=True))
    assert a.variables.names == b.variables.names
    for sa, sb in zip(a.segments, b.segments):
        assert sa.name == sb.name and sa.parent == sb.parent
        np.testing.assert_allclose(sa.origin, sb.origin)
    assert b.lofts and not b.ellipsoids


def _write(tmp_path, text):
    p = tmp_path / "body.toml"
    p.write_text(text)
    return p


def _base():
    return default_body_path().read_text()


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda s: s.replace('parent = "l_upper_arm"', 'parent = "l_uper_arm"', 1),
         r"segment\[\d+\]\.parent: unknown parent 'l_uper_arm'"),
        (lambda s: re.sub(r"semi_axes = \[\s*[0-9.]+", "semi_axes = [ -0.1", s, count=1),
         r"ellipsoid\[0\]\.semi_axes: semi-axes must be positive"),
        (lambda s: s.replace('name = "pelvis_hips"', 'name = "pelvis_hips"\ncolor = [1, 0, 0]', 1),
         r"ellipsoid\[0\]\.color: unknown key"),
        (lambda s: s.replace('name = "tilt"', 'name = "somersault"', 1),
         r"variable\[4\]\.name: duplicate variable 'somersault'"),
    ],
)  # fmt: skip
def test_bad_body_files_name_file_and_field(tmp_path, edit, message):
    p = _write(tmp_path, edit(_base()))
    with pytest.raises(InputError, match=message) as info:
        load_body(p)
    msg = str(info.value)
    assert msg.startswith(str(p)) and "\n" not in msg


def test_missing_body_file(tmp_path):
    with pytest.raises(InputError, match="file does not exist"):
        load_body(tmp_path / "none.toml")


def test_segments_for_variables_adds_parents():
    body = load_body(default_body_path())
    segs = [body.segments[i].name for i in body.segments_for_variables(["l_forearm_elevation"])]
    assert segs == ["pelvis", "abdomen", "thorax", "l_clavicle", "l_upper_arm", "l_forearm"]


def test_each_part_is_read_at_its_first_vertex():
    """``BodyMesh.part_first_vertex``: per part (the body file's order), a vertex of that part,
    whose segment and colour are the part's in the body file."""
    from mitrack.body.mesh import body_mesh

    for path in (default_body_path(), default_body_path(smooth=True)):
        body = load_body(path)
        parts = body.ellipsoids or body.lofts
        mesh = body_mesh(body)
        first = mesh.part_first_vertex()
        assert len(first) == len(parts) == len(mesh.part_names)
        assert np.array_equal(mesh.part[first], np.arange(len(parts)))
        assert np.all(first[1:] > first[:-1]) and first[0] == 0
        assert [int(s) for s in mesh.segment[first]] == [p.segment for p in parts]
        np.testing.assert_allclose(mesh.colours[first], [p.colour for p in parts])
