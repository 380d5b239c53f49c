"""Evaluation noise levels as data: what is flown is what is recorded, your own levels (per
scenario too), and observer noise an evaluation cannot honour is refused in one line."""

from __future__ import annotations

import json

import pytest

from landing.cli import main
from landing.runs.config import load_run_config
from landing.tables import dump_toml
from landing.errors import ConfigError

GPS = "[eval.noise.gps]\nnoise_position_m = 0.3\nnoise_velocity_m_s = 0.5\n"


def _eval(capsys, *args: str) -> dict:
    main(["eval", "--controller", "pi", "--trials", "4", "--quiet", "--json", *args])  # an error exits
    return json.loads(capsys.readouterr().out)


def _error(capsys, *args: str) -> str:
    with pytest.raises(SystemExit) as exc:
        main(["eval", "--controller", "pi", "--trials", "4", "--quiet", *args])
    err = capsys.readouterr().err
    assert exc.value.code == 1
    assert err.count("\n") == 1, err
    return err


def test_observer_noise_in_a_conditions_file_is_refused_naming_the_fix(tmp_path, capsys):
    path = tmp_path / "noise.toml"
    path.write_text("[vehicle.observer]\nnoise_position_m = 0.3\n")
    err = _error(capsys, "--scenarios", "rpm1.6", "--noise", "none", "--config", str(path))
    assert "noise_position_m = 0.3 cannot be honoured" in err and "[eval.noise.NAME]" in err and "--noise NAME" in err


def test_observer_noise_of_a_scenario_is_refused(registry):
    data = {"eval": {"scenarios": [{"name": "loud", "motion": "static",
                                    "vehicle": {"observer": {"noise_velocity_m_s": 0.4}}}]}}
    with pytest.raises(ConfigError, match=r"'loud'.*noise_velocity_m_s = 0.4 cannot be honoured"):
        load_run_config(registry, data, {}, {})


def test_an_unknown_level_lists_the_levels(tmp_path, capsys):
    path = tmp_path / "gps.toml"
    path.write_text(GPS)
    err = _error(capsys, "--scenarios", "static", "--noise", "gsp", "--config", str(path))
    assert "unknown noise level 'gsp' (levels: none, paper, both, gps;" in err


@pytest.mark.parametrize("workers", ["1", "2"])
def test_a_level_of_your_own_is_flown_and_recorded(tmp_path, capsys, workers):
    path = tmp_path / "gps.toml"
    path.write_text(GPS)
    res = _eval(capsys, "--scenarios", "static", "--noise", "none,gps", "--config", str(path), "--workers", workers)
    assert res["noise"] == {"static": {"noiseless": {"noise_position_m": 0.0, "noise_velocity_m_s": 0.0},
                                       "gps": {"noise_position_m": 0.3, "noise_velocity_m_s": 0.5}}}
    assert set(res["success_rate"]["static"]) == {"noiseless", "gps"}
    # flown: the noisy observations make the PI's set-point jitter
    jitter = {lv: m["jitter_per_s"] for lv, m in res["metrics"]["static"].items()}
    assert jitter["gps"] > 10 * jitter["noiseless"]
    # and travel further: the amplitude beside the count, in degrees per second
    travel = {lv: m["setpoint_travel_deg_per_s"] for lv, m in res["metrics"]["static"].items()}
    assert travel["gps"] > 10 * travel["noiseless"] > 0
    # the run's observer noise (the training's) is not presented as flown
    assert not {"noise_position_m", "noise_velocity_m_s"} & set(res["conditions"]["vehicle"]["observer"])


def test_the_paper_level_is_recorded_with_its_values(capsys):
    res = _eval(capsys, "--scenarios", "static", "--noise", "paper", "--workers", "1")
    assert res["noise"] == {"static": {"noisy": {"noise_position_m": 0.1, "noise_velocity_m_s": 0.25}}}


def test_a_scenario_gives_a_level_its_own_values(tmp_path, capsys):
    path = tmp_path / "scen.toml"
    path.write_text(GPS + '[[eval.scenarios]]\nname = "calm"\nmotion = "static"\n'
                    '[[eval.scenarios]]\nname = "rough"\nmotion = "static"\n'
                    '[eval.scenarios.noise.gps]\nnoise_position_m = 0.6\nnoise_velocity_m_s = 1.0\n')
    res = _eval(capsys, "--noise", "gps", "--config", str(path), "--workers", "1")
    assert res["noise"]["calm"]["gps"] == {"noise_position_m": 0.3, "noise_velocity_m_s": 0.5}
    assert res["noise"]["rough"]["gps"] == {"noise_position_m": 0.6, "noise_velocity_m_s": 1.0}
    assert res["scenarios"]["rough"]["noise"] == {"gps": {"noise_position_m": 0.6, "noise_velocity_m_s": 1.0}}


def test_levels_a_run_file_defines_survive_its_run_folder(registry):
    import tomllib

    data = {"eval": {"noise": {"levels": "none,gps", "gps": {"noise_position_m": 0.3, "noise_velocity_m_s": 0.5}},
                     "scenarios": [{"name": "rough", "motion": "static",
                                    "noise": {"gps": {"noise_position_m": 0.6, "noise_velocity_m_s": 1.0}}}]}}
    cfg = load_run_config(registry, data, {}, {})
    assert cfg.eval.levels == ["noiseless", "gps"]
    again = load_run_config(registry, tomllib.loads(dump_toml(cfg.to_toml_dict())), {}, {})
    assert again.eval == cfg.eval and again.scenarios == cfg.scenarios
    assert again.eval.cell_noise("gps", again.scenarios[0]).noise_position_m == 0.6


@pytest.mark.parametrize("table, match", [
    ({"none": {"noise_position_m": 1.0}}, "'none' is a built-in level"),
    ({"gps": {"noise_position_m": -1.0}}, "must be a finite number >= 0"),
    ({"gps": {"noise_meters": 1.0}}, "unknown key 'eval.noise.gps.noise_meters'"),
    ({"levels": "paper,paper"}, "given twice"),
    ({"levels": 3}, "must be a string"),
])
def test_bad_level_tables_are_one_line_errors(registry, table, match):
    with pytest.raises(ConfigError, match=match):
        load_run_config(registry, {"eval": {"noise": table}}, {}, {})
