import numpy as np
import pytest

from mitrack.cli import main
from mitrack.io.toml import scenes_dir


def test_render_writes_images_masks_and_through_mask(tmp_path, capsys):
    pose = tmp_path / "pose.csv"
    pose.write_text("frame,time_s,pelvis_vertical,l_arm_abduction\n0,0.0,1.0,90\n")
    out = tmp_path / "out"
    rc = main(["render", str(scenes_dir() / "tiny-test.toml"), "--pose", str(pose),
               "--out", str(out), "--spp", "4"])  # fmt: skip
    assert rc == 0
    for cam in ("front", "side"):
        for kind in ("model", "mask"):
            assert (out / f"{kind}_{cam}.png").is_file()
        img = np.load(out / f"model_{cam}.npy")
        labels = np.load(out / f"labels_{cam}.npy")
        assert img.shape == (90, 120, 3) and labels.shape == (90, 120)
        assert 300 < (labels >= 0).sum() < 3000
    # a target pattern gives target-through-mask images
    rc = main(["render", str(scenes_dir() / "tiny-test.toml"), "--pose", str(pose), "--out",
               str(out), "--spp", "4", "--target", str(out / "model_{camera}.png")])  # fmt: skip
    assert rc == 0 and (out / "through_mask_front.png").is_file()


def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys):
    pose = tmp_path / "pose.csv"
    pose.write_text("frame,time_s,pelvis_height\n0,0.0,1.0\n")
    rc = main(["render", str(scenes_dir() / "tiny-test.toml"), "--pose", str(pose), "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "\n" not in err
    assert "pose.csv: column 'pelvis_height': unknown pose variable" in err
    rc = main(["render", str(tmp_path / "missing.toml"), "--out", str(tmp_path)])
    assert rc == 2 and "missing.toml: file does not exist" in capsys.readouterr().err


def test_help_lists_every_command(capsys):
    from mitrack.cli import COMMANDS

    with pytest.raises(SystemExit) as exit_:
        main(["--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    assert all(name in out for name in COMMANDS)


def test_a_missing_command_module_is_a_clear_error(monkeypatch, capsys):
    import mitrack.cli as cli

    monkeypatch.setattr(cli, "COMMANDS", cli.COMMANDS + ("nosuch",))
    assert main(["--help"]) == 1
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "mitrack.commands.nosuch" in err and "reinstall mitrack" in err
