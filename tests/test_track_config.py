"""mitrack.track.config: the tracking settings in tables by phase, read strictly, validated
from their fields' metadata, and the shipped example equal to the defaults."""

import json
from dataclasses import fields, is_dataclass, replace

import pytest

from mitrack.io.toml import InputError
from mitrack.track.config import (
    CheckSettings,
    CoarseSettings,
    FineSettings,
    RenderSettings,
    TrackConfig,
    example_config_path,
    example_toml,
)


def _read(tmp_path, text):
    p = tmp_path / "t.toml"
    p.write_text(text)
    return TrackConfig.from_file(p)


def test_the_shipped_example_holds_every_default():
    path = example_config_path()
    assert path.is_file() and path.parent.name == "configs"
    assert TrackConfig.from_file(path) == TrackConfig()
    assert path.read_text() == example_toml()  # every key, each after its doc
    text = path.read_text()
    for f in fields(TrackConfig):
        sub = getattr(TrackConfig(), f.name)
        if is_dataclass(sub):
            assert f"[track.{f.name}]" in text
            assert all(f"\n{g.name} = " in text for g in fields(sub))


def test_every_setting_has_a_short_doc():
    def walk(cls):
        for f in fields(cls):
            assert f.metadata.get("doc"), f.name
            assert len(f.metadata["doc"]) < 240, f.name  # one or two lines
            if is_dataclass(f.metadata["type"]):
                yield from walk(f.metadata["type"])
            else:
                yield f

    assert len(list(walk(TrackConfig))) > 40


def test_keyword_construction_and_overrides():
    assert TrackConfig(optimizer="stepping").optimizer == "stepping"
    cfg = TrackConfig(fine=FineSettings(iterations=3))
    assert cfg.fine.iterations == 3 and cfg.fine.valley_search == "newton" and cfg.render == RenderSettings()
    cfg = replace(cfg, render=replace(cfg.render, spp=16))
    assert (cfg.render.spp, cfg.fine.iterations) == (16, 3)
    with pytest.raises(AttributeError):
        cfg.seed = 3  # frozen
    json.dumps(TrackConfig().to_dict())  # bench_track and the run's checkpoint write it
    assert TrackConfig().to_dict()["fd"]["variables"] == ["pelvis_vertical"]


def test_a_file_overrides_the_tables_it_names(tmp_path):
    cfg = _read(
        tmp_path,
        '[track]\nseed = 3\n\n[track.fine]\niterations = 4\n\n[track.fd]\nkinds = ["translation"]\n'
        "\n[track.render]\nscale = 1\n",
    )
    assert cfg.seed == 3 and cfg.fine.iterations == 4 and cfg.fine.passes == 1
    assert cfg.fd.kinds == ("translation",) and cfg.fd.variables == ("pelvis_vertical",)
    assert cfg.render.scale == 1.0 and isinstance(cfg.render.scale, float)
    assert cfg.coarse == CoarseSettings() and cfg.checks == CheckSettings()
    base = TrackConfig(optimizer="stepping")
    p = tmp_path / "t.toml"
    assert TrackConfig.from_file(p, base).optimizer == "stepping"  # over a base


def test_joint_passes_follow_the_tables():
    assert [(p.number, p.scale) for p in TrackConfig().joint_passes] == [(1, 0.25), (2, 0.5)]
    cfg = TrackConfig(fine=FineSettings(passes=2, iterations=6), coarse=CoarseSettings(iterations=5))
    assert [(p.scale, p.iterations, p.rounds, p.shrink) for p in cfg.joint_passes] == [
        (0.25, 5, 0, 0.5), (0.5, 6, 2, 0.25), (0.5, 6, 2, 0.125)]  # fmt: skip
    assert [p.scale for p in TrackConfig(coarse=CoarseSettings(scale=0.0)).joint_passes] == [0.5]
    assert TrackConfig(fine=FineSettings(passes=0)).first_scale == 0.5


@pytest.mark.parametrize("text, match", [
    ("[track]\nsppp = 8", r"t.toml: track.sppp: unknown key \(allowed: optimizer, ballistic, seed"),
    ("[track.fine]\nsteps = 8", r"t.toml: track.fine.steps: unknown key \(allowed: passes, iterations"),
    ("[track.gpu]\nx = 1", r"t.toml: track.gpu: unknown key"),
    ("[tracking]\nx = 1", r"t.toml: tracking: unknown key"),
    ("[track]\nfine = 3", r"t.toml: track.fine: expected a table, got 3"),
    ("[track]\nspp = 8", r"t.toml: track.spp: moved to \[track.render\] spp"),
    ("[track]\ncoarse_scale = 0.5", r"t.toml: track.coarse_scale: moved to \[track.coarse\] scale"),
    ("[track]\njoint_iterations = 4", r"t.toml: track.joint_iterations: moved to \[track.fine\] iterations"),
    ("[track]\nfd_step = 0.5", r"t.toml: track.fd_step: moved to \[track.fd\] step"),
    ("[track]\npasses = 2", r"t.toml: track.passes: moved to \[track.fine\] passes \(now the number of fine"),
    ("[track]\nreseeds = 2", r"t.toml: track.reseeds: removed \(an experiment that was off by default\)"),
    ("[track]\ncoarse_fallback = true", r"t.toml: track.coarse_fallback: removed"),
    ("[track]\nsign_spp = 16", r"t.toml: track.sign_spp: removed"),
    ('[track]\noptimizer = "newton"', r"t.toml: track.optimizer: 'newton' is not one of gradient, stepping"),
    ("[track.fd]\nstep = 0.0", r"t.toml: track.fd.step: must be > 0, got 0.0"),
    ('[track.fd]\nscheme = "backward"', r"t.toml: track.fd.scheme: 'backward' is not one of central, forward"),
    ('[track.fd]\nfallback_scheme = "complex"', r"track.fd.fallback_scheme: 'complex' is not one of central"),
    ('[track.fd]\nkinds = ["joints"]', r"t.toml: track.fd.kinds: 'joints' is not one of translation, orientation"),
    ("[track.fd]\nvariables = [3]", r"t.toml: track.fd.variables: expected a list of names, got \[3\]"),
    ("[track.hierarchy]\nscan_step_deg = 0.0", r"t.toml: track.hierarchy.scan_step_deg: must be > 0, got 0.0"),
    ('[track.coarse]\ngradient = "adjoint"', r"t.toml: track.coarse.gradient: 'adjoint' is not one of ad, fd"),
    ("[track.coarse]\nad_spp = -4", r"t.toml: track.coarse.ad_spp: must be >= 0, got -4"),
    ("[track.coarse]\niterations = 2.5", r"t.toml: track.coarse.iterations: expected an integer, got 2.5"),
    ("[track.coarse]\nscale = 5.0", r"t.toml: track.coarse.scale: must be <= 4, got 5.0"),
    ('[track.render]\nad_integrator = "studio"', r"track.render.ad_integrator: 'studio' is not one of .*projective"),
    ("[track.render]\nad_edge_spp = -1", r"t.toml: track.render.ad_edge_spp: must be >= 0, got -1"),
    ("[track.render]\nspp = 0", r"t.toml: track.render.spp: must be >= 1, got 0"),
    ("[track.render]\nscale = 0.0", r"t.toml: track.render.scale: must be > 0, got 0.0"),
    ('[track.render]\nregion = "box"', r"t.toml: track.render.region: 'box' is not one of masked, full, window"),
    ("[track.render]\ncrop = 1", r"t.toml: track.render.crop: expected true or false, got 1"),
    ("[track.render]\nfinal_window_margin = -0.05", r"t.toml: track.render.final_window_margin: must be >= 0"),
    ('[track.fine]\nvalley_search = "bfgs"', r"t.toml: track.fine.valley_search: 'bfgs' is not one of newton, lines"),
    ("[track.fine]\nvalley_step = 0.0", r"t.toml: track.fine.valley_step: must be > 0, got 0.0"),
    ("[track.fine]\niterations = true", r"t.toml: track.fine.iterations: expected an integer, got True"),
    ("[track.descent]\nmin_step = -0.1", r"t.toml: track.descent.min_step: must be >= 0, got -0.1"),
    ("[track.fine]\nextra_iterations = -1", r"t.toml: track.fine.extra_iterations: must be >= 0, got -1"),
    ("[track.coarse]\nextra_iterations = 1.5", r"t.toml: track.coarse.extra_iterations: expected an integer"),
    ("[track.descent]\nextra_iterations = 4", r"t.toml: track.descent.extra_iterations: moved to \[track.coarse\] "
     r"extra_iterations and \[track.fine\] extra_iterations"),
    ("[track]\nextra_iterations = 4", r"t.toml: track.extra_iterations: moved to \[track.coarse\]"),
    ("[track.descent]\nextra_gain = -0.001", r"t.toml: track.descent.extra_gain: must be >= 0, got -0.001"),
    ("[track.refine]\nsettle = -1.0", r"t.toml: track.refine.settle: must be >= 0, got -1.0"),
    ("[track.start]\nprior_weight = -0.1", r"t.toml: track.start.prior_weight: must be >= 0, got -0.1"),
    ("[track.start]\nprior_weight = inf", r"t.toml: track.start.prior_weight: must be <= 1, got inf"),
    ("[track.start]\nprior_weight = nan", r"t.toml: track.start.prior_weight: must be >= 0, got nan"),
    ("[track.checks]\ncoarse_retry = -1.0", r"t.toml: track.checks.coarse_retry: must be >= 0, got -1.0"),
    ('[track.checks]\nlimb_scan_deg = "40"', r"t.toml: track.checks.limb_scan_deg: expected a number, got '40'"),
])  # fmt: skip
def test_config_is_strict(tmp_path, text, match):
    with pytest.raises(InputError, match=match):
        _read(tmp_path, text + "\n")


def test_config_built_in_code_is_validated_too():
    for table, name in (("descent", "min_step"), ("refine", "settle"), ("render", "window_margin"),
                        ("render", "final_window_margin")):  # fmt: skip
        cfg = TrackConfig()
        bad = replace(cfg, **{table: replace(getattr(cfg, table), **{name: -1})})
        with pytest.raises(InputError, match=rf"TrackConfig.{table}.{name}: must be >= 0, got -1"):
            bad.validate()
    with pytest.raises(InputError, match=r"TrackConfig.fine: expected FineSettings, got 3"):
        TrackConfig(fine=3).validate()
    with pytest.raises(InputError, match=r"TrackConfig.optimizer: 'newton' is not one of gradient, stepping"):
        TrackConfig(optimizer="newton").validate()
    TrackConfig(render=RenderSettings(scale=1)).validate()  # an integer for a float setting is fine
