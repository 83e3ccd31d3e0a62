"""Configs: the YAML files in configs/ match the schemas, and bad keys or values are named in the error."""
import dataclasses

import pytest

from gcdata.config import ConfigError, load_config
from gcdata.render import RenderConfig, load_render_config
from gcdata.simulate import SimulateConfig, load_simulate_config


def test_config_files_hold_the_defaults():
    from gceval.config import EvalConfig, load_eval_config

    assert dataclasses.asdict(load_render_config()) == dataclasses.asdict(RenderConfig())
    assert dataclasses.asdict(load_simulate_config()) == dataclasses.asdict(SimulateConfig())
    assert dataclasses.asdict(load_eval_config()) == dataclasses.asdict(EvalConfig())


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
