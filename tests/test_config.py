"""Configs: the YAML files in configs/ match the schemas, and bad keys or values are named in the error."""
import dataclasses

import pytest

from gcdata.config import ConfigError, load_config
from gcdata.render import RenderConfig, load_render_config
from gcdata.simulate import SimulateConfig, load_simulate_config


def test_config_files_hold_the_defaults():
    """Each configs/NAME.yaml loads back to its dataclass's defaults (the YAML is written from them)."""
    from conftest import ROOT
    from gcdata.cli import CONFIGS
    from gceval.cli import CONFIGS as EVAL_CONFIGS

    for name, cls in {**CONFIGS, **EVAL_CONFIGS}.items():
        assert dataclasses.asdict(load_config(cls, ROOT / "configs" / f"{name}.yaml")) == dataclasses.asdict(cls()), name
    assert dataclasses.asdict(load_render_config()) == dataclasses.asdict(RenderConfig())
    assert dataclasses.asdict(load_simulate_config()) == dataclasses.asdict(SimulateConfig())


def test_config_command_prints_yaml_that_loads_back(tmp_path, capsys):
    """`gcdata config render` prints the defaults as YAML; edited and given back with --config, it is what runs."""
    from gcdata.cli import main

    assert main(["config", "render"]) == 0
    text = capsys.readouterr().out
    assert text.startswith("# ") and "resolution: 512" in text and "# image width and height, pixels" in text
    p = tmp_path / "render.yaml"
    p.write_text(text.replace("resolution: 512", "resolution: 96"))
    assert load_render_config(p).resolution == 96
    with pytest.raises(SystemExit):
        main(["config", "nope"])
    assert "invalid choice: 'nope'" in capsys.readouterr().err


def test_unknown_key_is_named(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("resolution: 256\nspp_count: 4\n")
    with pytest.raises(ConfigError, match=r"c.yaml: unknown key 'spp_count'"):
        load_config(RenderConfig, p)


def test_bad_type_and_value_are_named(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("resolution: big\n")
    with pytest.raises(ConfigError, match=r"key 'resolution': must be an integer"):
        load_config(RenderConfig, p)
    p.write_text("trajectories: [zigzag, spiral]\n")
    with pytest.raises(ConfigError, match="spiral"):
        load_config(RenderConfig, p)
    p.write_text("progressive:\n  outlier_k: many\n")
    with pytest.raises(ConfigError, match=r"progressive.outlier_k"):
        load_config(SimulateConfig, p)
    p.write_text("progressive:\n  no_such_measure: true\n")
    with pytest.raises(ConfigError, match="no_such_measure"):
        load_config(SimulateConfig, p)


def test_cli_flags_override_keys():
    cfg = load_render_config(None, {"spp": 7, "seed": None})
    assert cfg.spp == 7 and cfg.seed == RenderConfig().seed
    s = load_simulate_config(None, {"progressive.outlier_removal": False})
    assert s.progressive.outlier_removal is False and s.progressive.open_hole_detection is True


def test_flags_of_a_section_two_levels_down_reach_it(capsys):
    """`gceval run --free-space-samples 8` sets options.progressive.free_space_samples (a flag two sections down
    once failed as an unknown key of `options`), and leaves its neighbours at their defaults."""
    from gceval.cli import main as gceval_main
    from gceval.config import EvalConfig, load_eval_config

    c = load_eval_config(None, {"options.progressive.free_space_samples": 8, "options.step_deg": 90.0})
    assert c.options.progressive.free_space_samples == 8 and c.options.step_deg == 90.0
    assert c.options.progressive.outlier_removal is EvalConfig().options.progressive.outlier_removal
    with pytest.raises(ConfigError, match=r"unknown key 'options.progressive.nope'"):
        load_eval_config(None, {"options.progressive.nope": 1})
    assert gceval_main(["run", "--method", "ours", "--free-space-samples", "0", "--assets", "/nonexistent"]) == 2
    assert "key 'options.progressive.free_space_samples': must be >= 1, got 0" in capsys.readouterr().err


def test_cli_reports_config_errors(tmp_path, capsys):
    from gcdata.cli import main

    p = tmp_path / "c.yaml"
    p.write_text("resolutoin: 256\n")
    assert main(["render", str(tmp_path), str(tmp_path / "out"), "--config", str(p)]) == 2
    assert "unknown key 'resolutoin'" in capsys.readouterr().err


def test_variant_probe_picks_a_working_backend():
    """Probed in a subprocess; here (CPU, libLLVM 19 installed) that is the LLVM backend."""
    from gcdata.render.variant import choose_variant, llvm_candidates

    v = choose_variant()
    assert v in ("cuda_ad_rgb", "llvm_ad_rgb", "scalar_rgb")
    if any("19" in c for c in llvm_candidates()):
        assert v in ("cuda_ad_rgb", "llvm_ad_rgb")


def test_every_config_is_checked_when_made():
    """Every config dataclass derives from Config: bounds and choices declared beside the fields are checked
    however the config is made (YAML, flags, Python, a nested section given as a mapping)."""
    from gcdata.config import Config
    from gcdata.progressive import ProgressiveConfig
    from gcdata.splits import SplitConfig
    from gceval.config import EvalConfig, LeaderboardConfig, MethodOptions, ProtocolConfig

    for cls in (RenderConfig, SimulateConfig, SplitConfig, ProgressiveConfig, EvalConfig, LeaderboardConfig,
                MethodOptions, ProtocolConfig):
        assert issubclass(cls, Config), cls
        cls()  # the defaults pass their own constraints
    with pytest.raises(ConfigError, match=r"SimulateConfig: key 'progressive.outlier_k': must be >= 1, got 0"):
        SimulateConfig(progressive={"outlier_k": 0})
    with pytest.raises(ConfigError, match=r"keys 'val' \+ 'test'"):
        SplitConfig(val=0.5, test=0.5)
    cfg = RenderConfig(fov_deg=30, random_elevation_deg=[-10, 10])  # converted as from YAML
    assert cfg.fov_deg == 30.0 and isinstance(cfg.fov_deg, float) and cfg.random_elevation_deg == (-10.0, 10.0)
    with pytest.raises(ConfigError, match="low end"):
        RenderConfig(random_elevation_deg=(20.0, -20.0))


def test_yaml_anchors_without_aliases_load(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("spp: &n 8\nresolution: 64\n")  # an anchor alone expands nothing
    assert load_config(RenderConfig, p).spp == 8
    p.write_text("spp: &n 8\nrandom_views: *n\n")
    with pytest.raises(ConfigError, match=r"c.yaml: line 2: YAML aliases \(\*n\) are not allowed"):
        load_config(RenderConfig, p)


def test_help_groups_flags_by_section(capsys):
    """`gceval run --help` groups the flags: the protocol's (--protocol, --resolution), the engine's (--workers),
    the methods' options (--completer) and the progressive engine's, each under its section's title."""
    import pytest

    from gceval.cli import main

    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = capsys.readouterr().out
    sections = {}
    current = None
    for line in text.splitlines():
        if line.endswith(" keys:"):
            current = line[:-len(" keys:")]
        elif current and line.strip().startswith("--"):
            sections.setdefault(current, []).append(line.split()[0])
    assert {"--protocol", "--resolution", "--spp"} <= set(sections["protocol"])
    assert "--workers" in sections["engine"] and "--completer" in sections["options"]
    assert "--splat-radius-scale" in sections["options.progressive"]
    assert "--method" not in sum(sections.values(), [])  # the run's own keys stay at the top


class NamedVariants:
    """A plug-in method that names its own variants (no `reconstruct` is needed to derive a run name)."""

    @classmethod
    def variant_name(cls, options, defaults):
        return [f"depth{options.poisson_depth}"] if options.poisson_depth != defaults.poisson_depth else []

    def reconstruct(self, inp):  # pragma: no cover - not run here
        raise NotImplementedError


def test_a_method_class_names_its_own_variants():
    """The default results folder name comes from the method's class (Method.variant_name): ours names its
    completers, trajectory and step; a plug-in names what it wants; the oracle stays "oracle"."""
    from gceval.config import load_eval_config

    name = lambda **ov: load_eval_config(None, ov).run_name()
    assert name(method="ours", options={"completer": "learned", "trajectory": "circular"}) == "ours-learned-circular"
    assert name(method="oracle", options={"step_deg": 30}) == "oracle"
    assert name(method="test_config:NamedVariants", options={"poisson_depth": 7}) == "NamedVariants-depth7"
    assert name(method="test_config:NamedVariants") == "NamedVariants"


def test_each_builtin_method_names_the_option_sections_it_reads(capsys):
    """The run's options are the union of per-method sections (one dataclass each): every key belongs to a section,
    each built-in names the sections it reads, `--method NAME --help` lists their flags, and the bag's keys (and so
    every existing result's fingerprint) are what they were before the split."""
    import dataclasses

    from gceval.cli import main as gceval_main
    from gceval.config import MeshingOptions, MethodOptions, OursOptions, ShapePriorOptions
    from gceval.methods import BUILTINS, METHODS

    sections = [b for b in MethodOptions.__mro__[1:] if dataclasses.is_dataclass(b)]
    keys = [f.name for f in dataclasses.fields(MethodOptions)]
    assert sorted(keys) == sorted({f.name for s in sections for f in dataclasses.fields(s)})
    assert set(keys) == {"completer", "image_completer", "depth_completer", "depth_estimator", "learned_silhouette",
                         "learned_weights", "proxy_front", "trajectory", "step_deg", "random_views", "random_elevation_deg",
                         "proxy_thickness", "proxy_stride", "poisson_depth", "poisson_iters", "trim_distance",
                         "density_trim", "color_subdivisions", "min_component_fraction", "pred", "command",
                         "command_env", "max_faces", "progressive"}
    read = {name: METHODS.load(name).options_read() for name in BUILTINS}
    assert set().union(*read.values()) == set(keys)  # no key that no built-in reads
    assert METHODS.load("ours").option_sections == (OursOptions, ShapePriorOptions, MeshingOptions)
    assert read["mirror"] == ["proxy_thickness", "proxy_stride"] and "pred" in read["precomputed"]
    with pytest.raises(SystemExit):
        gceval_main(["run", "--method", "mirror", "--help"])
    out = capsys.readouterr().out.split("method 'mirror' reads these options of the run:")[1]
    assert "ShapePriorOptions" in out and "--proxy-stride" in out and "--completer" not in out
    with pytest.raises(SystemExit):
        gceval_main(["run", "--method", "ours", "--help"])
    out = capsys.readouterr().out.split("method 'ours' reads these options of the run:")[1]
    assert "--step-deg" in out and "--outlier-k" in out and "--poisson-depth" in out and "--pred" not in out


def test_choice_keys_are_literals_listed_in_help():
    """A key with fixed values is a Literal (or a list of them): its flag shows the values in --help as argparse
    shows choices, refuses another naming the flag, and the config's error names the key and the values."""
    import argparse

    from gcdata.config import add_config_flags, overrides_from_args
    from gceval.config import LeaderboardConfig

    p, q, r = argparse.ArgumentParser(), argparse.ArgumentParser(), argparse.ArgumentParser()
    add_config_flags(p, RenderConfig)
    add_config_flags(q, SimulateConfig)
    add_config_flags(r, LeaderboardConfig)
    assert "--sampler {independent,stratified,multijitter,orthogonal,ldsampler}" in p.format_help()
    assert "--front-axis {+z,-z,+x,-x}" in p.format_help() and "--engine {local,ray}" in p.format_help()
    assert "--edit-kinds {part,local} [{part,local} ...]" in q.format_help()
    assert "--latex-ci {pm,brackets}" in r.format_help()
    for argv in (["--edit-kinds", "local,part"], ["--edit-kinds", "local", "part"]):
        assert overrides_from_args(q.parse_args(argv), SimulateConfig)["edit_kinds"] == ["local", "part"]
    with pytest.raises(ConfigError, match=r"key 'trajectory': must be one of zigzag, circular, got 'spiral'"):
        load_simulate_config(None, {"trajectory": "spiral"})
    with pytest.raises(ConfigError, match=r"key 'edit_kinds'\[1\]: must be one of part, local, got 'cut'"):
        SimulateConfig(edit_kinds=["part", "cut"])  # type: ignore[list-item]
