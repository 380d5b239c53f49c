"""The `landing` command as a user runs it: exit codes, one-line errors, JSON keys."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest


def landing(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", "from landing.cli import main; main()", *args],
                          capture_output=True, text=True, timeout=timeout)


def test_help_lists_the_commands():
    out = landing("--help")
    assert out.returncode == 0
    for cmd in ("run", "train", "eval", "plugins", "hparams", "bench"):
        assert cmd in out.stdout


def test_plugins_json_lists_in_tree_components_by_kind():
    out = landing("plugins", "--json")
    assert out.returncode == 0, out.stderr
    comps = {k: {c["name"] for c in v} for k, v in json.loads(out.stdout)["components"].items()}
    assert {"mujoco", "pybullet", "jsbsim"} <= comps["simulator"]
    assert {"static", "rpm", "eight"} <= comps["platform_motion"]
    assert comps["discretizer"] == {"curriculum"} and "dq" in comps["agent"]


def test_hparams_json_matches_the_paper():
    h = json.loads(landing("hparams", "--case", "simulation-rpm1.6", "--json").stdout)
    assert round(h["theta_max_deg"], 3) == 21.377 and h["f_ag_hz"] == 22.92
    assert round(h["t0_s"], 3) == 2.652 and round(h["v_max_m_s"], 3) == 3.394 and h["n_cs"] == 4
    assert [round(r, 3) for r in h["r_max"]] == [5.054, 4.131, 3.392, 2.801, 2.328]
    assert [round(q, 4) for q in h["q_scaling"]] == [0.8173, 0.8211, 0.8257, 0.8312]
    for key in ("delta_theta_deg", "omega_mp_rad_s", "a_mp_max_m_s2", "p_lim", "v_lim"):
        assert key in h
    hw = json.loads(landing("hparams", "--case", "hardware-rpm0.4", "--json").stdout)
    assert hw["n_cs"] == 3 and round(hw["v_max_m_s"], 3) == 0.8 and round(hw["theta_max_deg"], 2) == 5.59


@pytest.mark.parametrize("args, message", [
    (["run", "--sim", "mujuco"], "error: unknown simulator 'mujuco' (available: "),
    (["run", "--agent", "dqn"], "error: unknown agent 'dqn' (available: "),
    (["run", "--case", "simulation-rpm2"], "error: unknown case 'simulation-rpm2' (available: "),
    (["hparams", "--case", "nope"], "error: unknown case 'nope'"),
    (["eval", "/nonexistent/run"], "error: run folder /nonexistent/run not found"),
    (["bench", "--envs", "0"], "error: --envs 0: need at least 1 environment"),
    (["eval", "--controller", "pi", "--scenarios", "rpm1.6,nowhere", "--trials", "1"], "error: unknown scenario 'nowhere'"),
    (["eval", "--controller", "pi", "--gusts"],
     "error: --wind-direction and --gusts need --wind SPEED"),
    (["eval", "--controller", "pi", "--scenarios", "static,wobble"],
     "error: unknown scenario 'wobble' (scenarios: static, rpm0.4"),
    (["eval", "--controller", "pi", "--scenarios", "eight:speed=1"],
     "error: scenario 'eight:speed=1': unknown key 'eight.speed' (valid keys in [eight]: speed_m_s, radius_m)"),
    (["eval", "--controller", "pi", "--scenarios", "rpm:speed_m_s=-1"],
     "speed_m_s = -1.0 must be >= 0"),
    (["matrix", "--controllers", "pi", "--sims", "mujoco,gazebo"], "error: unknown simulator 'gazebo'"),
])
def test_user_errors_are_one_line_with_exit_1(args, message):
    out = landing(*args)
    assert out.returncode == 1, out.stdout + out.stderr
    assert message in out.stderr
    assert "Traceback" not in out.stderr and len(out.stderr.strip().splitlines()) == 1


def test_bad_config_file_names_the_key(tmp_path):
    cfg = tmp_path / "run.toml"
    cfg.write_text('case = "simulation-rpm1.6"\n[case_overrides]\nsigma = 1.2\n')
    out = landing("run", "--config", str(cfg))
    assert out.returncode == 1 and "sigma = 1.2 is invalid; it must be in (0, 1)" in out.stderr
    cfg.write_text('[train]\nsuccess_neded = 3\n')
    out = landing("train", "--config", str(cfg))
    assert out.returncode == 1 and "unknown key 'train.success_neded'" in out.stderr


def test_truncated_run_folder_is_a_one_line_error(tmp_path):
    (tmp_path / "config.toml").write_text('case = "simulation-rpm1.6"\nseeds = 1\n')
    (tmp_path / "seed_0.npz").write_bytes(b"PK\x03\x04 truncated")
    (tmp_path / "seed_0.json").write_text('{"format_version": 1, "agent": "dq", "shape": [5, 3, 3, 3, 7, 3], '
                                         '"case": "simulation-rpm1.6", "discretizer": "curriculum", '
                                         '"state_shape": [5, 3, 3, 3, 7]}')
    out = landing("eval", str(tmp_path), "--trials", "1", "--scenarios", "static")
    assert out.returncode == 1 and "truncated or not a landing table file" in out.stderr
    (tmp_path / "seed_0.json").write_text('{"format_version": 99}')
    out = landing("eval", str(tmp_path), "--trials", "1")
    assert out.returncode == 1 and "format version 99" in out.stderr


def test_eval_prints_the_touchdown_figures_as_numbers_not_python_dicts():
    out = landing("eval", "--controller", "pi", "--scenarios", "static", "--trials", "2", "--noise", "none")
    assert out.returncode == 0, out.stderr
    assert "{'median'" not in out.stdout and "'p95'" not in out.stdout
    row = next(line for line in out.stdout.splitlines() if "v_down_m_s" in line)
    assert "(p95 " in row, row


def test_a_controller_beside_a_run_flies_the_runs_case_overrides_and_vehicle(tmp_path):
    """`landing eval RUN --controller pi`: the same trials as the run's agent, so the run's own
    case (here its start raised to 3.2 m, 2.8 m over the deck: 28 s at the paper's 0.1 m/s, past
    the trial's 23 s) and vehicle (a heavier true body), not the case preset's."""
    cfg = tmp_path / "run.toml"
    cfg.write_text('[case_overrides]\nz_init_train_m = 3.2\nz_init_eval_m = 3.2\n'
                   '[vehicle.true_body]\nscale = { mass_kg = 1.05 }\n'
                   '[train]\nsuccess_needed = 2\nsuccess_window = 3\nmax_episodes_per_step = 4\n')
    run = tmp_path / "run"
    out = landing("run", "--method", "paper", "--seeds", "1", "--config", str(cfg), "--trials", "1", "--out", str(run),
                  "--quiet")
    assert out.returncode == 0, out.stderr
    out = landing("eval", str(run), "--controller", "pi", "--scenarios", "static", "--trials", "2", "--noise", "none",
                  "--json")
    assert out.returncode == 0, out.stderr
    pi = json.loads(out.stdout)["results"]["pi"]["metrics"]["static"]["noiseless"]
    assert pi["timeouts"] == 2 and pi["success_rate"] == 0.0, pi  # from 2.5 m it lands every time
    preset = json.loads(landing("eval", "--controller", "pi", "--scenarios", "static", "--trials", "2", "--noise",
                                "none", "--json").stdout)["metrics"]["static"]["noiseless"]  # one result: no "results" table
    assert preset["success_rate"] == 1.0
