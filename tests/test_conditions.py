"""Conditions as data: bodies, model mismatch, wind on every simulator, randomization."""

from __future__ import annotations

import csv
import math
import subprocess
import sys

import numpy as np
import pytest

import landing
import landing.runs as runlib
from landing.registry import build_registry
from landing.runs.config import load_run_config
from landing.types import PlatformGeometry, Setpoints
from landing.vehicle.disturbance import DisturbanceConfig
from landing.vehicle.simulated import SimulatedVehicle, VehicleConfig
from landing.vehicle.wind import GustModel, WindConfig

REG = build_registry()
SIMS = REG.names("simulator")


def _landing(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", "from landing.cli import main; main()", *args],
                          capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("table, message", [
    ("mass_kg = -1.0", "vehicle.body: vehicle body: mass_kg = -1.0 is invalid; it must be a finite number > 0"),
    ("inertia_kg_m2 = [0.01, 0.01]", "vehicle.body.inertia_kg_m2 must be a list of 3 floats, got 2 values"),
    ("inertia_kg_m2 = [0.0, 0.01, 0.01]", "inertia_kg_m2 = (0.0, 0.01, 0.01) is invalid; it must be three numbers > 0"),
    ("preset = \"blimp\"", "unknown vehicle 'blimp' (available: crazyflie2, hummingbird, iris)"),
    ("max_rotor_speed_rad_s = 300.0", "thrust-to-weight ratio 0.44"),
    ("scale = {mass_kg = 0.0}", "scale.mass_kg = 0.0 must be a factor > 0"),
])
def test_a_wrong_body_field_is_a_one_line_error(tmp_path, table, message):
    path = tmp_path / "body.toml"
    path.write_text(f"[vehicle.body]\n{table}\n")
    out = _landing("eval", "--controller", "pi", "--config", str(path), "--trials", "1")
    assert out.returncode == 1, out.stdout
    assert message in out.stderr and len(out.stderr.strip().splitlines()) == 1, out.stderr


def test_body_preset_overrides_and_model_mismatch_resolve_and_round_trip():
    data = {"vehicle": {"body": {"preset": "iris", "mass_kg": 1.6},
                        "true_body": {"scale": {"mass_kg": 1.2, "inertia_kg_m2": 0.5}}}}
    cfg = load_run_config(REG, data, {}, {})
    iris = REG.build("vehicle", "iris", None)
    assert cfg.body == landing.VehicleParams(**{**iris.__dict__, "mass_kg": 1.6})
    assert cfg.true_body.mass_kg == pytest.approx(1.92)
    assert cfg.true_body.inertia_kg_m2 == pytest.approx(tuple(0.5 * j for j in iris.inertia_kg_m2))
    again = load_run_config(REG, cfg.to_toml_dict(), {}, {})  # what a run folder records reloads the same
    assert again.body == cfg.body and again.true_body == cfg.true_body


def test_a_scenario_sets_its_own_true_body_and_the_results_record_it():
    data = {"eval": {"scenarios": [{"name": "heavy", "motion": "static",
                                    "vehicle": {"true_body": {"scale": {"mass_kg": 1.3}}}},
                                   {"name": "static"}]}}
    cfg = load_run_config(REG, data, {"controller": "pi"}, {})
    ev = cfg.eval.__class__(trials=2, batch=2, noise="none", vehicle=cfg.vehicle)
    res = runlib.evaluate_controller(REG, cfg, "pi", cfg.component("controller")[1], None, ev, 0)
    assert res["scenarios"]["heavy"]["vehicle"] == {"true_body": {"scale": {"mass_kg": 1.3}}}
    assert res["conditions"]["body"]["mass_kg"] == landing.HUMMINGBIRD.mass_kg
    # 30 % heavier than the controller believes: the v_z PID's integral still carries it down
    assert res["success_rate"]["heavy"]["noiseless"] == 1.0
    heavy_td = res["metrics"]["heavy"]["noiseless"]["time_to_touchdown_s"]
    assert heavy_td != res["metrics"]["static"]["noiseless"]["time_to_touchdown_s"]


def _hover(sim: str, seconds: float, wind: WindConfig, seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Level hover (attitude 0, v_z 0) in wind: wind velocity and position histories (per 10 ms)."""
    case = landing.get_case("simulation-rpm1.6")
    geometry = PlatformGeometry(size_xy_m=case.platform_size_m)
    vconf = VehicleConfig(disturbance=DisturbanceConfig(wind=wind))
    simulator = REG.build("simulator", sim, None, n_envs=1, vehicle=landing.HUMMINGBIRD, platform=geometry,
                          timestep_s=vconf.timestep_s, gravity_m_s2=vconf.gravity_m_s2, seed=0)
    motion = REG.build("platform_motion", "static", landing.plugins.motion_basic.StaticConfig(x_m=40.0), n_envs=1,
                       case=case)
    veh = SimulatedVehicle(simulator, motion, vehicle=landing.HUMMINGBIRD, platform=geometry,
                           agent_rate_hz=100.0, config=vconf, seed=seed)
    veh.reset(np.ones(1, bool), np.array([[0.0, 0.0, 5.0]]), 0.0, Setpoints.hold(1, 0.0, 0.0))
    winds, pos = [], []
    try:
        for _ in range(int(round(seconds * 100))):
            veh.advance()
            winds.append(veh._wind_v[0].copy())
            pos.append(veh.vehicle_state().position_m[0].copy())
    finally:
        simulator.close()
    return np.array(winds), np.array(pos)


def test_the_same_wind_seed_flies_the_same_gusts_on_every_simulator():
    wind = WindConfig(speed_m_s=3.0, direction_deg=30.0, gusts=GustModel.DRYDEN)
    runs = {sim: _hover(sim, 3.0, wind) for sim in SIMS}
    ref_wind, ref_pos = runs["mujoco"]
    assert np.std(ref_wind[:, 2]) > 0.05  # gusts, not only the mean
    for sim, (w, pos) in runs.items():
        np.testing.assert_array_equal(w, ref_wind, err_msg=sim)  # the gust history is the core's
        # and the vehicles it pushes agree within the cross-simulator open-loop tolerance (2 cm)
        assert np.abs(pos - ref_pos).max() < 0.02, (sim, np.abs(pos - ref_pos).max())
    assert np.linalg.norm(ref_pos[-1, :2]) > 0.2  # the wind moved it


def test_a_level_vehicle_drifts_downwind_as_the_rotor_drag_model_predicts():
    """Rotor drag F = n c_d w_hover v_air acts at the hubs, h above the centre: the attitude loop
    (a PD, torque gain K_R) holds a tilt h F / K_R against its moment, which adds m g h / K_R of
    the drag again. So a vehicle commanded level tends to the wind speed with
    tau = m / (n c_d w_hover (1 + m g h / K_R)), and after t it has drifted
    U (t - tau (1 - exp(-t / tau)))."""
    from landing.vehicle.flight import AttitudeGains

    u, t = 3.0, 4.0
    _, pos = _hover("mujoco", t, WindConfig(speed_m_s=u, direction_deg=90.0))
    hb, g = landing.HUMMINGBIRD, 9.8
    w_hover = math.sqrt(hb.mass_kg * g / (4 * hb.rotor_force_constant_n_s2))
    lever = 1 + hb.mass_kg * g * hb.rotor_hub_height_m / AttitudeGains().attitude[0]
    tau = hb.mass_kg / (4 * hb.rotor_drag_coefficient * w_hover * lever)
    predicted = u * (t - tau * (1 - math.exp(-t / tau)))
    assert pos[-1, 1] == pytest.approx(predicted, rel=0.02)  # toward +y (90 degrees)
    # crosswind: the rolling moment (n c_r w |v_air| about the air velocity) tilts it sideways a little
    assert abs(pos[-1, 0]) < 0.1 * predicted
    without_lever = u * (t - tau * lever * (1 - math.exp(-t / (tau * lever))))
    assert abs(pos[-1, 1] - without_lever) > 0.04 * predicted  # the test tells the two models apart


def test_wind_on_every_simulator_from_the_cli():
    for sim in SIMS:
        out = _landing("eval", "--controller", "pi", "--sim", sim, "--scenarios", "static", "--trials", "2",
                       "--noise", "none", "--wind", "4", "--gusts", "--json")
        assert out.returncode == 0, out.stderr
        assert '"speed_m_s": 4.0' in out.stdout and '"gusts": "dryden"' in out.stdout


RANDOM = {"eval": {"randomize": {"body": {"mass_kg": {"scale": [0.8, 1.2]}},
                                 "observer": {"delay_samples": {"integers": [0, 4]}},
                                 "wind": {"speed_m_s": {"uniform": [0.0, 5.0]}},
                                 "motion": {"speed_m_s": {"uniform": [0.4, 1.6]}}}}}


def test_evaluation_randomization_is_reproducible_and_recorded():
    cfg = load_run_config(REG, RANDOM, {"controller": "pi"}, {})
    ev = cfg.eval.__class__(trials=4, batch=4, noise="none", vehicle=cfg.vehicle, randomize=cfg.eval.randomize)
    a = runlib.evaluate_controller(REG, cfg, "pi", cfg.component("controller")[1], ["rpm1.6"], ev, 7)
    b = runlib.evaluate_controller(REG, cfg, "pi", cfg.component("controller")[1], ["rpm1.6"], ev, 7)
    c = runlib.evaluate_controller(REG, cfg, "pi", cfg.component("controller")[1], ["rpm1.6"], ev, 8)
    draws = a["randomization"]["rpm1.6"]["noiseless"]
    assert draws == b["randomization"]["rpm1.6"]["noiseless"] and a["metrics"] == b["metrics"]
    assert draws["body.mass_kg"] != c["randomization"]["rpm1.6"]["noiseless"]["body.mass_kg"]
    mass = np.array(draws["body.mass_kg"]) / landing.HUMMINGBIRD.mass_kg
    assert len(mass) == 4 and np.all((mass >= 0.8) & (mass <= 1.2)) and len(set(mass)) == 4
    assert set(draws["observer.delay_samples"]) <= {0.0, 1.0, 2.0, 3.0, 4.0}
    assert len(draws["success"]) == 4


def test_randomization_off_leaves_the_trials_untouched():
    cfg = load_run_config(REG, {}, {"controller": "pi"}, {})
    ev = cfg.eval.__class__(trials=3, batch=3, noise="both", vehicle=cfg.vehicle)
    res = runlib.evaluate_controller(REG, cfg, "pi", cfg.component("controller")[1], ["rpm0.8"], ev, 3)
    assert "randomization" not in res


def test_a_bad_randomization_table_is_a_one_line_error(tmp_path):
    for body, message in [
        ("[train.randomize.body]\narm_length_m = {scale = [0.9, 1.1]}",
         "unknown key 'randomize.body.arm_length_m' (randomizable per episode: mass_kg, inertia_kg_m2"),
        ("[eval.randomize.wind]\nspeed_m_s = {uniform = [5, 2]}", "uniform = [5, 2] needs low <= high"),
        ("[eval.randomize.observer]\ndelay_samples = {uniform = [0, 2]}", "use integers = [low, high]"),
        ("[eval.randomize.wind]\nspeed_m_s = 3", "must be one distribution table like {uniform = [low, high]}"),
    ]:
        path = tmp_path / "r.toml"
        path.write_text(body + "\n")
        out = _landing("eval", "--controller", "pi", "--config", str(path), "--trials", "1") if body.startswith(
            "[eval") else _landing("train", "--config", str(path), "--out", str(tmp_path / "run"))
        assert out.returncode == 1 and message in out.stderr, out.stderr
        assert len(out.stderr.strip().splitlines()) == 1


def test_training_randomization_is_drawn_per_episode_and_logged(tmp_path):
    data = {"seeds": 1, "train": {"envs_per_seed": 4, "randomize": {"body": {"mass_kg": {"scale": [0.9, 1.1]}},
                                                                    "wind": {"speed_m_s": {"uniform": [0.0, 3.0]}}}}}
    logs = []
    for k in range(2):
        cfg = load_run_config(REG, data, {}, {})
        out = tmp_path / f"run{k}"
        count = [0]

        def stop(progress, wall, count=count):
            count[0] += 1
            if count[0] > 600:  # a few episodes of the 4 environments
                raise KeyboardInterrupt

        with pytest.raises(KeyboardInterrupt):
            runlib.train(REG, cfg, out, on_progress=stop)
        with open(out / "episodes.csv") as fh:
            logs.append(list(csv.DictReader(fh)))
    assert logs[0] == logs[1] and len(logs[0]) >= 4
    mass = np.array([float(r["rand.body.mass_kg"]) for r in logs[0]]) / landing.HUMMINGBIRD.mass_kg
    wind = np.array([float(r["rand.wind.speed_m_s"]) for r in logs[0]])
    assert np.all((mass >= 0.9) & (mass <= 1.1)) and len(set(mass)) == len(mass)
    assert np.all((wind >= 0) & (wind <= 3))


def test_the_shipped_robust_suite_resolves_every_cell():
    from landing.evaluation.suites import load_suite, suite_names
    from landing.scenarios import apply_vehicle_tables

    assert "robust" in suite_names()
    cfg = load_run_config(REG, {"eval": {"scenarios": load_suite("robust")}}, {}, {})
    names = [s.name for s in cfg.eval_scenarios]
    assert names[:6] == ["static", "rpm0.4", "rpm0.8", "rpm1.2", "rpm1.6", "eight"] and len(names) == 20
    resolve = runlib.body_resolver(REG, cfg)
    bodies = {s.name: resolve(apply_vehicle_tables(cfg.vehicle, s.vehicle, s.name)) for s in cfg.eval_scenarios}
    hb = landing.HUMMINGBIRD
    assert bodies["iris"][0] == bodies["iris"][1] == REG.build("vehicle", "iris", None)
    assert bodies["mass+20%"][0] == hb and bodies["mass+20%"][1].mass_kg == pytest.approx(1.2 * hb.mass_kg)
    assert bodies["motor-lag-x2"][1].motor_time_constant_down_s == pytest.approx(0.05)
    assert bodies["static"] == (hb, hb)
    out = _landing("eval", "--controller", "pi", "--suite", "sturdy")
    assert out.returncode == 1 and "unknown suite 'sturdy' (shipped: deck, real-flight, robust, or a TOML file path)" in out.stderr


DECK_CELLS = ["ship-ss2", "ship-ss2-rpm1.2", "ship-ss2-eight", "ship-ss3", "ship-ss3-rpm1.2", "ship-ss3-eight",
              "ship-ss4", "ship-ss4-rpm1.2", "ship-ss4-eight", "ship-ss5", "ship-ss5-rpm1.2", "ship-ss5-eight",
              "incline-5", "incline-10", "incline-15", "incline-10-rpm1.2", "incline-10-eight",
              "incline-15-rpm1.2", "incline-15-eight", "stewart", "stewart-rpm1.2", "stewart-eight"]


def test_the_deck_suite_builds_every_cell_and_its_start_heights_hold_sea_states_4_and_5():
    """The deck suite's cells build their motions (sea state 4 on the scenarios' 3.3 m start, 5 on
    5.5 m); the same sea states from the case's 2.5 m start are refused by the fly zone, in one line."""
    from landing.evaluation.suites import load_suite

    cfg = load_run_config(REG, {"eval": {"scenarios": load_suite("deck")}}, {}, {})
    scen = {s.name: s for s in cfg.eval_scenarios}
    assert list(scen) == DECK_CELLS
    assert scen["ship-ss4"].start_height_m == 3.3 and scen["ship-ss5"].start_height_m == 5.5
    assert dict(scen["ship-ss5"].motion_config) == {"sea_state": 5} and scen["ship-ss5"].motion == "ship"
    make = runlib.motion_factory(REG, cfg.case)
    top = landing.PlatformGeometry().top_height_m
    t = np.linspace(0.0, 60.0, 601)[:, None] * np.ones(4)

    def flown(s):  # a trial's motion: its phases drawn at the episode's reset
        m = make(s, 4)
        m.reset(np.ones(4, bool), np.random.default_rng(3))
        return m.state(t)

    for s in cfg.eval_scenarios:
        st = flown(s)
        start = s.start_height_m or cfg.case.z_init_eval_m
        assert (st.position_m[..., 2] + top < start - 0.5 + 1e-9).all(), s.name  # below the start, with its clearance
        assert (st.position_m[..., 2] + top > 0.0).all(), s.name  # the deck's top stays above the ground
    heave = flown(scen["ship-ss4"]).position_m[..., 2]
    assert heave.std() > 0.2  # a sea state 4 deck heaves by decimetres
    from landing.scenarios import resolve_scenario

    with pytest.raises(landing.ConfigError, match="above the fly zone's limit 2.00 m"):
        make(resolve_scenario(REG, cfg.case, "ship:sea_state=4"), 1)
    with pytest.raises(landing.ConfigError, match=r"the deck reaches 4\.96 m .* to at least 5\.46"):
        make(resolve_scenario(REG, cfg.case, "ship:sea_state=5"), 1)


@pytest.mark.parametrize("deg", [10.0, 15.0])
@pytest.mark.parametrize("tag, path, path_config", [("rpm1.2", "rpm", {"speed_m_s": 1.2}), ("eight", "eight", {})])
def test_the_deck_suite_holds_each_static_tilt_also_on_a_moving_path(deg, tag, path, path_config):
    """incline-10/15 on rpm1.2 and eight: the deck keeps its pitch while it follows the level
    path exactly as that path alone does (the tilt carried, the horizontal motion unchanged)."""
    from landing.evaluation.suites import load_suite
    from landing.rotation import quat_to_matrix
    from landing.tables import from_dict

    cfg = load_run_config(REG, {"eval": {"scenarios": load_suite("deck")}}, {}, {})
    s = {c.name: c for c in cfg.eval_scenarios}[f"incline-{deg:g}-{tag}"]
    assert s.motion == "incline" and s.start_height_m is None
    assert dict(s.motion_config) == {"pitch_deg": deg, "horizontal": path,
                                     **({"horizontal_config": path_config} if path_config else {})}
    n = 3
    deck = runlib.motion_factory(REG, cfg.case)(s, n)
    level_cfg = from_dict(REG.get("platform_motion", path).config_type, path_config, path)
    level = REG.build("platform_motion", path, level_cfg, n_envs=n, case=cfg.case)
    for m in (deck, level):
        if hasattr(m, "reset"):
            m.reset(np.ones(n, bool), np.random.default_rng(5))
    t = np.linspace(0.0, 23.0, 231)[:, None] * np.ones(n)
    st, ref = deck.state(t), level.state(t)
    np.testing.assert_allclose(st.position_m[..., :2], ref.position_m[..., :2], atol=1e-12)
    np.testing.assert_allclose(st.velocity_m_s[..., :2], ref.velocity_m_s[..., :2], atol=1e-12)
    assert np.linalg.norm(ref.velocity_m_s[..., :2], axis=-1).max() > 0.5  # the deck does move
    normal_z = quat_to_matrix(st.quaternion_wxyz.reshape(-1, 4))[:, 2, 2]
    np.testing.assert_allclose(np.degrees(np.arccos(normal_z)), deg, atol=1e-9)
    assert np.ptp(st.position_m[..., 2]) < 1e-12  # a static tilt: no heave


def test_the_readme_conditions_file_is_valid():
    import tomllib
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    section = text[text.index("## Your own conditions"):]
    block = section[section.index("```toml") + 7:section.index("```", section.index("```toml") + 7)]
    data = tomllib.loads(block)
    cfg = load_run_config(REG, data, {}, {})
    assert cfg.body.mass_kg == 1.62 and cfg.true_body.mass_kg == pytest.approx(1.62 * 1.15)
    assert cfg.eval_scenarios[0].motion == "wander" and cfg.eval.randomize.active
