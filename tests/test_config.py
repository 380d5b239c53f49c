"""TOML run configs: precedence, unknown keys, types, impossible values, round trip."""

from __future__ import annotations

from pathlib import Path

import pytest

from landing.errors import ConfigError, UnknownComponentError
from landing.learning.training import CurriculumMode
from landing.runs.config import RunConfig, load_run_config
from landing.tables import dump_toml, load_toml


def _load(registry, data, choices=None, overrides=None) -> RunConfig:
    return load_run_config(registry, data, choices or {}, overrides or {})


def test_defaults(registry):
    cfg = _load(registry, {})
    assert cfg.case.name == "simulation-rpm1.6" and cfg.seeds == 4
    assert cfg.component("sim")[0] == "mujoco" and cfg.component("agent")[0] == "dq"
    assert cfg.train.curriculum is CurriculumMode.SEQUENTIAL and cfg.train.envs_per_seed == 1


def test_file_overrides_defaults_and_cli_overrides_file(registry):
    data = {"case": "simulation-rpm0.8", "seeds": 2, "sim": {"pybullet": {"solver_iterations": 50}},
            "train": {"envs_per_seed": 8, "curriculum": "no-transfer"}}
    cfg = _load(registry, data)
    assert cfg.case.name == "simulation-rpm0.8" and cfg.seeds == 2
    assert cfg.component("sim")[0] == "pybullet" and cfg.component("sim")[1].solver_iterations == 50
    assert cfg.train.envs_per_seed == 8 and cfg.train.curriculum is CurriculumMode.NO_TRANSFER
    cli = _load(registry, data, {"sim": "mujoco"}, {"case": "hardware-rpm0.4", "seeds": 3,
                                                    "train": {"envs_per_seed": 2}})
    assert cli.case.name == "hardware-rpm0.4" and cli.seeds == 3 and cli.component("sim")[0] == "mujoco"
    assert cli.train.envs_per_seed == 2 and cli.train.curriculum is CurriculumMode.NO_TRANSFER


@pytest.mark.parametrize("data, message", [
    ({"seedz": 3}, "unknown key 'seedz'"),
    ({"train": {"envs_per_sed": 3}}, r"unknown key 'train.envs_per_sed' \(valid keys in \[train\]: curriculum"),
    ({"agent": {"dq": {"gamma": "high"}}}, "agent.dq.gamma must be a number"),
    ({"case_overrides": {"sigma": 1.5}}, "sigma = 1.5 is invalid; it must be in \\(0, 1\\)"),
    ({"case_overrides": {"n_theta": 0}}, "n_theta = 0 is invalid; it must be an integer in 1..50"),
    ({"case_overrides": {"platform_size_m": 10.0}}, "smaller than the fly zone"),
    ({"train": {"curriculum": "parallel"}}, "valid: 'sequential', 'no-transfer', 'simultaneous'"),
    ({"vehicle": {"timestep_s": -0.002}}, r"timestep_s = -0.002 must be in \[1e-6, 0.1\] s"),
    ({"seeds": 0}, "seeds = 0 must be >= 1"),
    ({"eval": {"vehicle": {"timestep_s": 0.001}}}, "configured once, in \\[vehicle\\]"),
])
def test_bad_values_name_the_key_and_the_valid_range(registry, data, message):
    with pytest.raises(ConfigError, match=message):
        _load(registry, data)


def test_unknown_component_in_file(registry):
    with pytest.raises(UnknownComponentError, match=r"unknown simulator 'gazebo' \(available: .*mujoco"):
        _load(registry, {"sim": {"gazebo": {}}})


def test_resolved_config_round_trips_through_toml(registry, tmp_path):
    data = {"case": "hardware-rpm0.4", "seeds": 2, "case_overrides": {"k_man": 12.0},
            "agent": {"dq": {"cut_bootstrap_on_done": True}}, "vehicle": {"observer": {"filter_reset": "clean"}}}
    cfg = _load(registry, data)
    path = tmp_path / "config.toml"
    path.write_text(dump_toml(cfg.to_toml_dict()))
    again = _load(registry, load_toml(path))
    assert again == cfg
    assert again.case.k_man == 12.0 and again.case.f_ag_hz != cfg.case.replace(k_man=15.0).f_ag_hz


def test_bad_toml_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("seeds = [\n")
    with pytest.raises(ConfigError, match="is not valid TOML"):
        load_toml(path)
    with pytest.raises(ConfigError, match="not found"):
        load_toml(tmp_path / "missing.toml")


BENCH_CONFIGS = sorted((Path(__file__).parent.parent / "bench" / "configs").rglob("*.toml"))


@pytest.mark.parametrize("path", BENCH_CONFIGS, ids=[p.name for p in BENCH_CONFIGS])
def test_every_shipped_bench_config_is_a_valid_run_file(registry, path):
    """The run files RESULTS.md's commands name (`landing run --config bench/configs/...`) load."""
    cfg = _load(registry, load_toml(path))
    assert isinstance(cfg, RunConfig)


def test_the_100_hz_capture_config_sets_the_rate(registry):
    path = next(p for p in BENCH_CONFIGS if p.name == "robust_capture_100hz.toml")
    options = _load(registry, load_toml(path)).train.method_options
    assert options.capture_rate_hz == 100.0 and options.capture_mean_samples == 1  # every tick's observation
