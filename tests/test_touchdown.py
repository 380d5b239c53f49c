"""Touchdown outcomes: built trajectories through the contact record, the clean judgement, the
land detector on a real engine, and the paper's success untouched by the post-touchdown phase."""

from __future__ import annotations

import math

import numpy as np
import pytest

import landing
from landing.vehicle.contact import DISARM_THRUST_N, ContactRecord, LandDetectorConfig, box_lowest_and_tilt
from landing.errors import ConfigError
from landing.evaluation.outcomes import TouchdownConfig, judge, record_outcomes, touchdown_summary
from landing.testing import WithoutCompiledStep

BOX_HALF = np.asarray(landing.HUMMINGBIRD.collision_box_m) / 2  # 0.05, 0.05, 0.06
TOP = 0.305  # platform top (m)
HALF_EDGE = 0.5
DT = 0.01  # sensing period
WEIGHT = landing.HUMMINGBIRD.mass_kg * 9.8
CFG = TouchdownConfig()
CASES = ("clean", "hard", "force", "bounced", "slid_off", "tipped", "fast", "tilted")


def _quat_pitch(theta: float) -> np.ndarray:
    return np.array([math.cos(theta / 2), 0.0, math.sin(theta / 2), 0.0])


def _rest_z(theta: float = 0.0) -> float:
    """Centre height of the box resting on the deck with pitch ``theta`` (on an edge)."""
    return TOP + BOX_HALF[0] * abs(math.sin(theta)) + BOX_HALF[2] * math.cos(theta)


def _trajectory(kind: str) -> list[dict]:
    """Sensing ticks of one built trajectory: 20 ticks of approach, contact at tick 20, then
    the post-touchdown phase. Each tick: position, quaternion, vehicle velocity (world), engine
    contact and the engine's normal force over the tick."""
    v_down = {"hard": 1.0}.get(kind, 0.2)
    v_side = 0.8 if kind == "fast" else 0.1
    theta0 = math.radians(20.0) if kind == "tilted" else math.radians(3.0)
    ticks = []
    for k in range(20):  # approach: descending towards the deck, out of contact
        z = _rest_z(theta0) + v_down * DT * (20 - k)
        ticks.append(dict(p=[0.1 + v_side * DT * k, 0.0, z], q=_quat_pitch(theta0), v=[v_side, 0.0, -v_down],
                          contact=False, force=0.0))
    for k in range(20, 170):  # 1.5 s after the contact
        p, theta, contact, force = [0.3, 0.0, _rest_z()], 0.0, True, WEIGHT
        if k == 20:
            force = 50.0 if kind == "force" else 1.5 * WEIGHT
        if kind == "bounced" and 23 <= k < 30:  # up and out of contact: 3 cm of clearance
            p, contact, force = [0.3, 0.0, _rest_z() + 0.03], False, 0.0
        if kind == "slid_off" and k >= 100:  # slides over the edge and falls off the deck
            p, contact, force = [0.3 + 0.01 * (k - 99), 0.0, _rest_z() - (0.2 if k > 130 else 0.0)], k <= 125, 0.0
        if kind == "tipped" and k >= 60:  # rolls over an edge, past the box's stability angle
            theta = min(math.radians(90.0), math.radians(2.0) * (k - 59))
            p = [0.3, 0.0, _rest_z(theta)]
        ticks.append(dict(p=p, q=_quat_pitch(theta), v=[0.0, 0.0, 0.0], contact=contact, force=force))
    return ticks


def _fly(kinds: tuple[str, ...]) -> tuple[ContactRecord, np.ndarray]:
    """Feed the built trajectories (one environment each) through a watched contact record."""
    n = len(kinds)
    rec = ContactRecord(n)
    rec.forces = True
    rec.watched[:] = True
    trajs = [_trajectory(k) for k in kinds]
    for k in range(len(trajs[0])):
        rows = [t[k] for t in trajs]
        t = np.full(n, k * DT)
        pos = np.array([r["p"] for r in rows], dtype=float)
        quat = np.array([r["q"] for r in rows])
        rel_v = -np.array([r["v"] for r in rows], dtype=float)  # platform (at rest) minus vehicle
        for _ in range(5):  # five physics steps of the engine's force per tick
            rec.add_forces(np.array([r["force"] for r in rows]), DT / 5, t, 0.1)
        rec.tick(t + DT, pos, quat, rel_v, np.full(n, TOP), np.array([r["contact"] for r in rows]), True, BOX_HALF,
                 CFG.bounce_clearance_m)
    return rec, pos


def _judged(kinds: tuple[str, ...] = CASES) -> dict[str, dict[str, bool]]:
    rec, pos = _fly(kinds)
    n = len(kinds)
    out = record_outcomes(rec, pos, np.zeros((n, 3)), 2 * HALF_EDGE, CFG.tip_rad(BOX_HALF), np.ones(n, bool))
    out["success"] = np.ones(n, bool)
    verdict = judge(out, CFG, WEIGHT)
    table = {}
    for i, kind in enumerate(kinds):
        table[kind] = {"hard": bool(verdict["hard"][i]), "fast": bool(verdict["fast"][i]),
                       "tilted": bool(verdict["tilted"][i]), "bounced": bool(out["td_bounced"][i]),
                       "slid_off": bool(out["td_slid_off"][i]), "tipped": bool(out["td_tipped"][i]),
                       "on_deck": bool(out["td_on_deck"][i]), "clean": bool(verdict["clean"][i])}
    return table


# which criterion each built trajectory must fail (all the others it must pass)
FAILS = {"clean": set(), "hard": {"hard"}, "force": {"hard"}, "bounced": {"bounced"},
         "slid_off": {"slid_off"}, "tipped": {"tipped"}, "fast": {"fast"}, "tilted": {"tilted"}}


@pytest.mark.parametrize("kind", CASES)
def test_each_built_trajectory_fails_its_criterion_and_passes_the_others(kind: str) -> None:
    got = _judged()[kind]
    fails = FAILS[kind]
    for crit in ("hard", "fast", "tilted", "bounced", "slid_off", "tipped"):
        assert got[crit] == (crit in fails), f"{kind}: {crit} is {got[crit]}"
    leaves_deck = bool(fails & {"bounced", "slid_off", "tipped"})
    assert got["on_deck"] == (kind not in ("slid_off", "tipped")), kind
    assert got["clean"] == (not fails), kind
    assert leaves_deck or got["on_deck"]


def test_first_contact_figures_are_those_of_the_tick_before_the_contact() -> None:
    rec, _ = _fly(("clean", "hard", "tilted", "fast"))
    np.testing.assert_allclose(rec.v_down_m_s, [0.2, 1.0, 0.2, 0.2])
    np.testing.assert_allclose(rec.v_horizontal_m_s, [0.1, 0.1, 0.1, 0.8])
    np.testing.assert_allclose(np.degrees(rec.tilt_rad), [3.0, 3.0, 20.0, 3.0], atol=1e-9)
    np.testing.assert_allclose(rec.first_time_s, 0.21)
    # the peak is the 10 ms mean of the engine's force: the clean landing's contact tick carries 1.5 weights
    np.testing.assert_allclose(rec.peak_force_n[0], 1.5 * WEIGHT)
    # impulse: every step until 0.1 s after the first-contact time (the contact tick's 10 ms
    # included, its steps start at 0.20 s; then the steps starting 0.21 ... 0.31 s)
    assert rec.impulse_n_s[0] == pytest.approx(1.5 * WEIGHT * DT + 11 * WEIGHT * DT, rel=1e-9)


def test_no_watch_no_record() -> None:
    rec = ContactRecord(2)
    rec.forces = True
    rec.watched[:] = [True, False]
    rec.add_forces(np.array([10.0, 10.0]), 0.002, np.zeros(2), 0.1)
    q = np.tile([1.0, 0, 0, 0], (2, 1))
    rec.tick(np.full(2, 0.01), np.array([[0, 0, _rest_z()]] * 2, float), q, np.zeros((2, 3)), np.full(2, TOP),
             np.array([True, True]), True, BOX_HALF, 0.01)
    assert rec.touched.tolist() == [True, False] and rec.peak_step_force_n.tolist() == [10.0, 0.0]
    rec.reset(np.array([True, True]))
    assert not rec.touched.any() and not rec.peak_force_n.any()


def test_lowest_point_and_tilt() -> None:
    low, tilt = box_lowest_and_tilt(np.array([[0, 0, 1.0]]), _quat_pitch(math.radians(30))[None], BOX_HALF)
    assert tilt[0] == pytest.approx(math.radians(30))
    assert low[0] == pytest.approx(1.0 - 0.05 * math.sin(math.radians(30)) - 0.06 * math.cos(math.radians(30)))


def test_summary_has_median_and_p95_of_every_figure() -> None:
    rec, pos = _fly(CASES)
    n = len(CASES)
    out = record_outcomes(rec, pos, np.zeros((n, 3)), 1.0, CFG.tip_rad(BOX_HALF), np.ones(n, bool))
    out.update(success=np.ones(n, bool), touchdown=np.ones(n, bool), td_engine_first=np.ones(n, bool),
               td_contact_lag_s=np.zeros(n))
    v = judge(out, CFG, WEIGHT)
    out["clean"] = v["clean"]
    for k in ("hard", "fast", "tilted"):
        out["td_" + k] = v[k]
    s = touchdown_summary(out)
    assert s["clean_rate"] == pytest.approx(1 / n)
    for key in ("v_down_m_s", "v_horizontal_m_s", "tilt_deg", "peak_force_n", "impulse_n_s", "final_offset_m"):
        assert set(s[key]) == {"median", "p95"} and s[key]["p95"] >= s[key]["median"]
    assert s["bounced_rate"] == pytest.approx(1 / n) and s["tipped_rate"] == pytest.approx(1 / n)


@pytest.mark.parametrize("bad", [{"max_tilt_deg": 0}, {"max_v_down_m_s": -1.0}, {"post_touchdown_s": 0.0},
                                 {"idle_thrust_fraction": 1.0}, {"disarm_delay_s": -0.1}, {"tip_tilt_deg": 200.0},
                                 {"max_peak_force_weights": "3"}])
def test_touchdown_config_is_validated(bad: dict) -> None:
    with pytest.raises(ConfigError, match="eval.touchdown"):
        TouchdownConfig(**bad)


def test_eval_touchdown_table_in_a_run_file() -> None:
    from landing.config import load_run_config, to_dict
    from landing.registry import build_registry

    reg = build_registry()
    cfg = load_run_config(reg, {"eval": {"touchdown": {"max_tilt_deg": 10.0, "post_touchdown_s": 2.0}}}, {}, {})
    assert cfg.eval.touchdown == TouchdownConfig(max_tilt_deg=10.0, post_touchdown_s=2.0)
    assert "tip_tilt_deg" not in to_dict(cfg.eval.touchdown) or to_dict(cfg.eval.touchdown)["tip_tilt_deg"] is None
    with pytest.raises(ConfigError, match="unknown key 'eval.touchdown.max_tilt'"):
        load_run_config(reg, {"eval": {"touchdown": {"max_tilt": 10.0}}}, {}, {})
    with pytest.raises(ConfigError, match="max_v_down_m_s"):
        load_run_config(reg, {"eval": {"touchdown": {"max_v_down_m_s": 0.0}}}, {}, {})


# ----------------------------------------------------------------------------- on an engine


_Generic = WithoutCompiledStep


class _NoContact(_Generic):
    """A third-party-like simulator: no contact report, no forces, no compiled step."""

    def __init__(self, inner):
        super().__init__(inner)
        self.features = inner.features - {"compiled_step", "contact", "contact_force"}

    def __getattr__(self, name):
        if name in ("compiled_step", "contact_forces"):
            raise AttributeError(name)
        return getattr(self.inner, name)

    def contacts(self):
        return np.zeros(self.n_envs, dtype=bool)


def _descend(registry, sim_name: str, generic: bool = False, seconds: float = 4.0, motion_name: str = "static",
             wrap=None):
    from landing.case import get_case
    from landing.env import SimulatedVehicle
    from landing.types import PlatformGeometry, Setpoints

    case = get_case("simulation-rpm1.6")
    geometry = PlatformGeometry(size_xy_m=case.platform_size_m)
    sim = registry.build("simulator", sim_name, None, n_envs=2, vehicle=landing.HUMMINGBIRD, platform=geometry,
                         timestep_s=0.002, gravity_m_s2=9.8, seed=0)
    if generic:
        sim = _Generic(sim)
    if wrap is not None:
        sim = wrap(sim)
    motion = registry.build("platform_motion", motion_name, None, n_envs=2, case=case, rng=np.random.default_rng(1))
    veh = SimulatedVehicle(sim, motion, vehicle=landing.HUMMINGBIRD, platform=geometry, agent_rate_hz=10.0, seed=3)
    every = np.ones(2, bool)
    sp = Setpoints.hold(2, -0.4, 0.0)
    start = motion.state(np.zeros(2)).position_m + [0.0, 0.0, 0.305 + 0.06 + 0.4]
    veh.reset(every, start, 0.0, sp)
    veh.watch(np.array([True, False]), LandDetectorConfig(disarm_delay_s=1.0))
    thrust, t = [], []
    for _ in range(int(seconds * 10)):
        veh.advance(sp)
        thrust.append(None if veh.setpoints.thrust_n is None else veh.setpoints.thrust_n.copy())
        t.append(veh.t_local.copy())
    return veh, thrust, t


@pytest.mark.parametrize("sim_name", ["mujoco", "pybullet", "jsbsim"])
def test_land_detector_idles_then_disarms_on_every_engine(sim_name: str) -> None:
    from landing.registry import build_registry

    veh, thrust, t = _descend(build_registry(), sim_name)
    try:
        rec = veh.contact
        assert rec.touched.tolist() == [True, False] and rec.engine_first[0]  # only the watched one is recorded
        assert veh.touchdown.happened.all()
        first = rec.first_time_s[0]
        assert 0.5 < first < 2.0 and rec.v_down_m_s[0] == pytest.approx(0.4, abs=0.05)
        idle = landing.HUMMINGBIRD.thrust_to_weight * landing.HUMMINGBIRD.mass_kg * 9.8 * 0.12
        phases = [(tt[0], None if th is None else th[0]) for tt, th in zip(t, thrust)]
        assert any(first < tt < first + 0.9 and th == pytest.approx(idle) for tt, th in phases)
        assert all(th == DISARM_THRUST_N for tt, th in phases if tt > first + 1.1)
        assert thrust[-1] is None or np.isnan(thrust[-1][1])  # the unwatched vehicle flies on
        assert veh.fc.rotor_speed[0].max() < 1.0  # disarmed: the motors have stopped
        assert rec.in_contact[0] and not rec.bounced[0]
        # still on the deck, near where it touched (the deck carries a resting vehicle:
        # landing.testing.check_simulator)
        off = veh.vehicle_state().position_m[0, :2] - veh.platform_state().position_m[0, :2]
        assert np.abs(off).max() < 0.05
        assert rec.peak_force_n[0] > landing.HUMMINGBIRD.mass_kg * 9.8 * 0.5
        assert rec.peak_step_force_n[0] >= rec.peak_force_n[0] * 0.999
    finally:
        veh.sim.close()


def test_fused_and_generic_loops_record_the_same_contact() -> None:
    from landing.registry import build_registry

    reg = build_registry()
    a, _, _ = _descend(reg, "mujoco", generic=False, seconds=3.0, motion_name="rpm")
    b, _, _ = _descend(reg, "mujoco", generic=True, seconds=3.0, motion_name="rpm")
    assert a._fused is not None and b._fused is None
    assert a.contact.touched[0] and a.contact.peak_force_n[0] > 0  # a real contact to compare
    try:
        for name in ("first_time_s", "v_down_m_s", "v_horizontal_m_s", "tilt_rad", "peak_force_n", "peak_step_force_n",
                     "impulse_n_s", "max_tilt_rad"):
            np.testing.assert_allclose(getattr(a.contact, name), getattr(b.contact, name), rtol=0, atol=1e-9,
                                       equal_nan=True, err_msg=name)
        np.testing.assert_allclose(a.vehicle_state().position_m, b.vehicle_state().position_m, rtol=0, atol=1e-9)
    finally:
        a.sim.close()
        b.sim.close()


# ----------------------------------------------------------------------------- the paper's trial


@pytest.mark.parametrize("sim_name", ["mujoco", "jsbsim"])
def test_the_post_touchdown_phase_changes_nothing_of_the_papers_trial(sim_name: str) -> None:
    """The same trials with and without the phase: success, ending, times, errors, jitter identical."""
    import dataclasses

    from landing import run as runlib
    from landing.config import load_run_config
    from landing.registry import build_registry

    reg = build_registry()
    cfg = load_run_config(reg, {}, {"controller": "pi"}, {"eval": {"trials": 8, "batch": 8, "noise": "none"}})
    name, ctrl_cfg = cfg.component("controller")
    got = {}
    for td in (None, TouchdownConfig()):
        ev = dataclasses.replace(cfg.eval, touchdown=td)
        got[td is None] = runlib.evaluate_controller(reg, cfg, name, ctrl_cfg, ["rpm1.6"], ev, 7,
                                                     sim=(sim_name, reg.get("simulator", sim_name).config_type()))
    paper, watched = got[True]["metrics"]["rpm1.6"]["noiseless"], got[False]["metrics"]["rpm1.6"]["noiseless"]
    assert "clean_rate" not in paper and "clean_rate" in watched
    for key, value in paper.items():
        if key == "engine_contact_agreement":
            continue  # the old figure reads the engine's contact over a longer trial
        assert watched[key] == value, key
    assert watched["success_rate"] == 1.0 and watched["first_contact_agreement"] == 1.0


def test_the_report_figures_show_each_trial_by_outcome_and_the_approach(tmp_path) -> None:
    from landing.runs.touchdown_plots import plot_approach, plot_touchdown_scatter

    trials = {"offset_m": [0.1, 0.2, None, 0.4], "speed_m_s": [0.2, 0.9, 0.3, 0.25],
              "outcome": ["clean", "hard", "failed (paper)", "clean"],
              "approach": {"trial": [0], "t_s": [[-1.0, -0.5, 0.0]], "height_m": [[0.2, 0.1, 0.0]],
                           "offset_m": [[0.3, 0.2, 0.1]]}}
    by = {"pi": {"rpm1.6": {"noiseless": trials}}, "agent": {"rpm1.6": {"noiseless": trials}}}
    scatter = plot_touchdown_scatter(by, tmp_path / "td.png")
    assert scatter.path.is_file()
    lines = scatter.data[0]["lines"]
    (x, y), = lines["pi:clean"]
    assert x.tolist() == [0.2, 0.25] and y.tolist() == [0.1, 0.4]
    assert "pi:hard" in lines and "pi:failed (paper)" not in lines  # no offset: not drawn
    app = plot_approach(by, tmp_path / "app.png")
    (t, h), = app.data[0]["lines"]["agent:height"]
    assert t.tolist() == [-1.0, -0.5, 0.0] and h.tolist() == [0.2, 0.1, 0.0]


def test_a_simulator_without_contacts_gets_the_geometric_test_as_its_first_contact() -> None:
    from landing.registry import build_registry

    veh, thrust, t = _descend(build_registry(), "mujoco", wrap=_NoContact)
    try:
        rec = veh.contact
        assert not rec.forces and rec.touched[0] and not rec.engine_first[0]
        # the geometric test fires 5 mm above the deck: the first contact is the paper's touchdown tick
        assert rec.first_time_s[0] == pytest.approx(veh.touchdown.time_s[0])
        assert rec.v_down_m_s[0] == pytest.approx(0.4, abs=0.05)
        assert veh.fc.rotor_speed[0].max() < 1.0  # the land detector acted on it: disarmed
        assert rec.in_contact[0]  # resting on the deck, by the geometric test
    finally:
        veh.sim.close()
