"""The set-point law of the 2D landing (landing.descent): attitude mean, flare, the PI's flare."""

from __future__ import annotations

import dataclasses
import math

import landing
import numpy as np
import pytest
from landing import runs as runlib
from landing.case import get_case
from landing.errors import ConfigError
from landing.learning.controller import AgentController
from landing.learning.descent import PAPER_LAW, SetpointLaw, _descent_time_s, flare_descent_m_s, flare_v_z
from landing.learning.methods import setpoint_law
from landing.plugins.ctrl_pi import PIConfig
from landing.runs.config import load_run_config

SIM = get_case("simulation-rpm1.6")


def rel(n=1, p=(0.0, 0.0, -2.5)):
    return landing.RelativeState(np.tile(np.asarray(p, float), (n, 1)), np.zeros((n, 3)), np.zeros((n, 3)),
                                 np.zeros(n), np.zeros(n))


class Scripted:
    """An 'agent' whose greedy action is read from a script, one action per call."""

    def __init__(self, actions):
        self.actions = list(actions)

    def greedy(self, states):
        return np.full(len(states), self.actions.pop(0), dtype=np.int64)


class OneCell:
    state_shape = (6, 3, 3, 3, 7)

    def discretize(self, p, v, a, idx, step):
        out = np.zeros((len(p), 5), dtype=np.int64)
        out[:, 4] = idx
        return out


def test_flare_profile_is_the_descent_above_and_the_touchdown_speed_at_the_deck():
    h = np.array([5.0, 0.2, 0.1, 0.0, -0.05])
    v = flare_v_z(h, 0.12, 0.05, 0.2)
    assert v.tolist() == pytest.approx([-0.12, -0.12, -0.085, -0.05, -0.05])


def test_the_derived_descent_keeps_the_papers_time_to_the_deck():
    law = SetpointLaw.derived(SIM)
    height = SIM.z_init_eval_m - law.touchdown_height_m
    assert law.touchdown_height_m == pytest.approx(0.305 + 0.06)
    assert law.v_touchdown_m_s == pytest.approx(0.05)  # half the paper's 0.1 m/s
    assert law.v_descent_m_s > 0.1
    t = _descent_time_s(height, law.v_descent_m_s, law.v_touchdown_m_s, law.flare_height_m)
    assert t == pytest.approx(height / 0.1, rel=1e-9)
    # the flare by hand: constant above, then ln(v_d / v_t) / k through it
    k = (law.v_descent_m_s - 0.05) / 0.2
    assert t == pytest.approx((height - 0.2) / law.v_descent_m_s + math.log(law.v_descent_m_s / 0.05) / k)
    with pytest.raises(ConfigError, match="flare_height_m"):
        flare_descent_m_s(0.3, 0.1, 1e-5, 0.3)  # a flare down to 10 um/s cannot fit the 3 s


def test_attitude_mean_turns_the_grid_alternation_into_the_value_between():
    """Period-2 alternation 0, -dtheta, 0, -dtheta: the paper's law flies it (a reversal every
    step), the mean of two flies -dtheta/2 from the second step on."""
    script = [1, 0] * 6  # decrease, increase, ...
    dt = SIM.delta_theta_rad
    flown = {}
    for k, law in ((1, PAPER_LAW), (2, SetpointLaw(attitude_mean_samples=2))):
        ctrl = AgentController(Scripted([a for a in script for _ in (0, 1)]), OneCell(), SIM, 1, law)
        sp = landing.Setpoints.hold(1, -0.1, math.pi / 4)
        flown[k] = [ctrl(rel(), sp).pitch_rad[0] for _ in range(len(script))]
    assert flown[1] == pytest.approx([-dt, 0.0] * 6)
    assert flown[2][0] == pytest.approx(-dt / 2)  # the mean with the level start
    assert flown[2][1:] == pytest.approx([-dt / 2] * 11)
    # the paper's law passes the loop's v_z through; the flare replaces it from the height
    ctrl = AgentController(Scripted([2, 2]), OneCell(), SIM, 1, SetpointLaw.derived(SIM))
    sp = ctrl(rel(p=(0.0, 0.0, -(0.365 + 0.1))), landing.Setpoints.hold(1, -0.1, 0.0))
    assert sp.v_z_m_s[0] == pytest.approx(-(0.05 + (ctrl.law.v_descent_m_s - 0.05) * 0.5))
    ctrl = AgentController(Scripted([2, 2]), OneCell(), SIM, 1)
    assert ctrl(rel(p=(0.0, 0.0, -0.4)), landing.Setpoints.hold(1, -0.1, 0.0)).v_z_m_s[0] == -0.1


def test_reset_clears_the_attitude_memory():
    ctrl = AgentController(Scripted([0, 2, 2, 2]), OneCell(), SIM, 1, SetpointLaw(attitude_mean_samples=2))
    sp = landing.Setpoints.hold(1, -0.1, 0.0)
    ctrl(rel(), sp)
    ctrl.reset(np.ones(1, dtype=bool))
    assert ctrl(rel(), sp).pitch_rad[0] == 0.0  # neither the old index nor the old set-point


def test_the_law_is_an_option_of_the_robust_method_and_the_paper_always_flies_its_own(registry):
    opts = {"flare": True, "attitude_mean_samples": 2}
    robust = load_run_config(registry, {}, {}, {"train": {"method": "robust", "method_options": opts}})
    law = setpoint_law(robust)
    assert law.attitude_mean_samples == 2 and law.flare
    assert law.touchdown_height_m == pytest.approx(landing.PlatformGeometry().top_height_m
                                                   + robust.body.collision_bottom_m)
    # the flare is off by default (it costs the robust agents landings on the fast decks, RESULTS.md);
    # the robust method's own law is the capture with the mean of two ("the capture"), from the mean
    # of five ticks, and the deck-tilt bound
    default = setpoint_law(load_run_config(registry, {}, {}, {"train": {"method": "robust"}}))
    assert default.captures and default.attitude_mean_samples == 2 and not default.flare
    assert not default.levels and not default.gated and not default.sets_vertical
    assert default.bounds_deck_tilt and default.capture_mean_samples == 5  # and the deck-tilt bound
    off = {"capture": False, "attitude_mean_samples": 1, "deck_tilt": False}
    assert setpoint_law(load_run_config(registry, {}, {}, {"train": {"method": "robust",
                                                                      "method_options": off}})) is PAPER_LAW
    assert setpoint_law(load_run_config(registry, {}, {}, {"train": {"method": "ensemble"}})) is PAPER_LAW
    paper = load_run_config(registry, {}, {}, {"train": {"method": "paper", "method_options": opts}})
    assert setpoint_law(paper) is PAPER_LAW
    with pytest.raises(ConfigError, match="attitude_mean_samples"):
        load_run_config(registry, {}, {}, {"train": {"method": "robust", "method_options": {"attitude_mean_samples": 0}}})
    with pytest.raises(ConfigError, match="flare_height_m"):
        load_run_config(registry, {}, {}, {"train": {"method": "robust", "method_options": {"flare_height_m": 5.0}}})


def test_the_pi_flies_the_agents_flare_beside_it_and_its_own_loop_alone(registry):
    build = lambda cfg: registry.build("controller", "pi", cfg, case=SIM, n_envs=1)
    paper = build(PIConfig())
    paper(rel(p=(0.0, 0.0, -(0.365 + 0.1))), landing.Setpoints.hold(1, -0.1, 0.0))
    assert paper.velocity_setpoint_m_s[0, 2] == pytest.approx(0.1)  # the launch file's loop: saturated
    flare = build(PIConfig(vertical_law="flare"))
    sp = flare(rel(p=(0.0, 0.0, -(0.365 + 0.1))), landing.Setpoints.hold(1, -0.1, 0.0))
    want = flare.flare.v_z(np.array([-(0.365 + 0.1)]))[0]
    assert sp.v_z_m_s[0] == pytest.approx(want) and want == pytest.approx(-(0.05 + (flare.flare.v_descent_m_s
                                                                                     - 0.05) * 0.5))
    robust = load_run_config(registry, {}, {}, {"train": {"method": "robust", "method_options": {"flare": True}}})
    paper_run = load_run_config(registry, {}, {}, {"train": {"method": "paper"}})
    assert runlib.beside_agent(PIConfig(), robust).vertical_law == "flare"
    assert runlib.beside_agent(PIConfig(), paper_run).vertical_law == "paper"
    default = load_run_config(registry, {}, {}, {"train": {"method": "robust"}})
    assert runlib.beside_agent(PIConfig(), default).vertical_law == "paper"
    assert runlib.beside_agent(PIConfig(vertical_law="paper"), robust).vertical_law == "paper"  # the user's
    with pytest.raises(ConfigError, match="vertical_law"):
        PIConfig(vertical_law="glide")




def rel_at(h, p=(0.0, 0.0), v=(0.0, 0.0), n=1):
    """A relative state ``h`` above the touchdown height (0.365 m), horizontal p and v."""
    return landing.RelativeState(np.tile([p[0], p[1], -(0.365 + h)], (n, 1)), np.tile([v[0], v[1], 0.0], (n, 1)),
                                 np.zeros((n, 3)), np.zeros(n), np.zeros(n))


def test_the_landing_gate_holds_height_while_unsettled_and_descends_when_settled():
    law = SetpointLaw.derived(SIM, attitude_mean_samples=1, flare=True, gate=True)
    goal = SIM.goals(SIM.n_cs)
    assert law.gate_height_m == law.flare_height_m == 0.2
    assert law.gate_position_m == pytest.approx(goal["p"][-1] * SIM.p_max_m)  # the final goal cell
    assert law.gate_velocity_m_s == pytest.approx(goal["v"][-1] * SIM.v_max_m_s)
    # open from t_max less the flare's descent from the gate height less 0.5 s
    below = _descent_time_s(0.2, law.v_descent_m_s, law.v_touchdown_m_s, 0.2)
    assert law.gate_until_s == pytest.approx(SIM.t_max_eval_s - below - 0.5)
    flare_at = lambda h: law.v_z(np.array([-(0.365 + h)]))[0]
    fast_v = (0.0, 1.5 * law.gate_velocity_m_s)
    off_p = (1.5 * law.gate_position_m, 0.0)
    calm = (0.5 * law.gate_position_m, 0.5 * law.gate_position_m)
    cases = [  # (height, p, v, time) -> held?
        (0.1, (0.0, 0.0), fast_v, 1.0, True),
        (0.1, off_p, (0.0, 0.0), 1.0, True),
        (0.1, calm, (0.5 * law.gate_velocity_m_s, 0.0), 1.0, False),
        (0.3, (0.0, 0.0), fast_v, 1.0, False),  # above the gate: the descent goes on
        (0.1, (0.0, 0.0), fast_v, law.gate_until_s + 0.01, False),  # the time budget opens it
    ]
    for h, p, v, t, held in cases:
        r = rel_at(h, p, v)
        got = law.vertical(np.array([-0.1]), r.position_m, r.velocity_m_s, np.array([t]))[0]
        assert got == (0.0 if held else pytest.approx(flare_at(h))), (h, p, v, t)
    # through the agent's controller: its own clock from the reset
    ctrl = AgentController(Scripted([2] * 8), OneCell(), SIM, 1, law)
    sp = landing.Setpoints.hold(1, -0.1, 0.0)
    assert ctrl(rel_at(0.1, v=fast_v), sp).v_z_m_s[0] == 0.0
    assert ctrl(rel_at(0.1), sp).v_z_m_s[0] == pytest.approx(flare_at(0.1))
    ctrl.time_s[:] = law.gate_until_s
    assert ctrl(rel_at(0.1, v=fast_v), sp).v_z_m_s[0] == pytest.approx(flare_at(0.1))
    ctrl.reset(np.ones(1, dtype=bool))
    assert ctrl.time_s[0] == 0.0 and ctrl(rel_at(0.1, v=fast_v), sp).v_z_m_s[0] == 0.0
    # without a flare the gate acts on the paper's constant descent
    plain = SetpointLaw.derived(SIM, attitude_mean_samples=1, flare=False, gate=True)
    r = rel_at(0.1, v=fast_v)
    assert plain.vertical(np.array([0.0]), r.position_m, r.velocity_m_s, np.zeros(1))[0] == 0.0
    r = rel_at(0.1)
    assert plain.vertical(np.array([0.0]), r.position_m, r.velocity_m_s, np.zeros(1))[0] == pytest.approx(-0.1)


def test_the_level_off_limits_the_tilt_below_its_height_and_keeps_the_agents_indices():
    law = SetpointLaw.derived(SIM, attitude_mean_samples=1, flare=False, level=True)
    assert math.degrees(law.level_tilt_rad) == pytest.approx(14.0)  # the 15 deg clean limit less 1 deg
    assert not law.sets_vertical  # the vertical stays the loop's
    dt = SIM.delta_theta_rad
    # two grid steps in pitch and roll: 20.2 deg, past the limit
    for h, want in ((0.1, law.level_tilt_rad), (0.5, math.hypot(2 * dt, 2 * dt))):
        ctrl = AgentController(Scripted([0, 1, 0, 1]), OneCell(), SIM, 1, law)  # pitch +1 twice, roll -1 twice
        sp = landing.Setpoints.hold(1, -0.1, 0.0)
        for _ in range(2):
            out = ctrl(rel_at(h), sp)
        assert math.hypot(out.pitch_rad[0], out.roll_rad[0]) == pytest.approx(want), h
        assert out.pitch_rad[0] / out.roll_rad[0] == pytest.approx(-1.0)  # the direction kept
        assert ctrl.idx[:, 0].tolist() == [SIM.n_theta + 2, SIM.n_theta - 2]  # the agent's indices as chosen
        assert out.v_z_m_s[0] == -0.1
    # the index variant holds the indices instead
    ilaw = SetpointLaw.derived(SIM, attitude_mean_samples=1, flare=False, level=True, level_index=True)
    ctrl = AgentController(Scripted([0, 1, 0, 1]), OneCell(), SIM, 1, ilaw)
    for _ in range(2):
        out = ctrl(rel_at(0.1), landing.Setpoints.hold(1, -0.1, 0.0))
    assert math.hypot(out.pitch_rad[0], out.roll_rad[0]) <= ilaw.level_tilt_rad + 1e-9
    assert ctrl.idx[:, 0].tolist() == [SIM.n_theta + 1, SIM.n_theta - 1]  # the second moves undone


def test_level_off_and_gate_are_options_of_the_robust_method_only(registry):
    opts = {"level_off": True, "landing_gate": True, "attitude_mean_samples": 1}
    law = setpoint_law(load_run_config(registry, {}, {}, {"train": {"method": "robust", "method_options": opts}}))
    assert law.levels and law.gated and law.attitude_mean_samples == 1 and not law.flare
    assert law.level_height_m == 0.1 and math.degrees(law.level_tilt_rad) == pytest.approx(14.0)
    fast = setpoint_law(load_run_config(registry, {}, {}, {"train": {"method": "robust", "method_options": {
        "landing_gate": True, "gate_approach_s": 14.0}}}))
    assert fast.v_descent_m_s == pytest.approx((fast.touchdown_height_m * -1 + 2.5 - 0.2) / 14.0)
    assert not fast.levels and fast.sets_vertical and fast.captures  # the robust method's capture stays on
    # the gate opens in time for the paper's 0.1 m/s below it, whatever the approach above
    assert fast.gate_until_s == pytest.approx(23.0 - 0.2 / 0.1 - 0.5)
    paper = load_run_config(registry, {}, {}, {"train": {"method": "paper", "method_options": opts}})
    assert setpoint_law(paper) is PAPER_LAW
    with pytest.raises(ConfigError, match="level_off"):
        load_run_config(registry, {}, {}, {"train": {"method": "robust", "method_options": {"level_off": 1}}})
    with pytest.raises(ConfigError, match="level_tilt_deg"):
        load_run_config(registry, {}, {}, {"train": {"method": "robust", "method_options": {"level_tilt_deg": 95}}})
    with pytest.raises(ConfigError, match="gate_approach_s"):
        load_run_config(registry, {}, {}, {"train": {"method": "robust", "method_options": {"gate_approach_s": 0}}})
    with pytest.raises(ConfigError, match="gate_velocity_m_s"):
        SetpointLaw(gate_height_m=0.2, gate_velocity_m_s=-1.0)


def test_the_pi_flies_the_agents_gate_beside_it(registry):
    robust = load_run_config(registry, {}, {}, {"train": {"method": "robust",
                                                          "method_options": {"landing_gate": True, "flare": True}}})
    agent_law = setpoint_law(robust)
    pi_cfg = runlib.beside_agent(PIConfig(), robust)
    assert pi_cfg.landing_gate is True and pi_cfg.vertical_law == "flare"
    assert runlib.beside_agent(PIConfig(), load_run_config(registry, {}, {}, {"train": {"method": "robust"}})
                               ).landing_gate is False
    pi = registry.build("controller", "pi", pi_cfg, case=robust.case, n_envs=2, vehicle=robust.body)
    for key in ("gate_height_m", "gate_position_m", "gate_velocity_m_s", "gate_until_s", "touchdown_height_m",
                "v_descent_m_s", "v_touchdown_m_s"):
        assert getattr(pi.gate, key) == pytest.approx(getattr(agent_law, key)), key
    td = agent_law.touchdown_height_m
    p = np.array([[0.0, 0.0, -(td + 0.1)], [0.0, 0.0, -(td + 0.1)]])
    v = np.array([[2 * agent_law.gate_velocity_m_s, 0.0, 0.0], [0.0, 0.0, 0.0]])
    pi(landing.RelativeState(p, v, np.zeros((2, 3)), np.zeros(2), np.zeros(2)), landing.Setpoints.hold(2, -0.1, 0.0))
    assert pi.velocity_setpoint_m_s[0, 2] == 0.0  # unsettled: hold height
    assert pi.velocity_setpoint_m_s[1, 2] == pytest.approx(-agent_law.v_z(p[1:, 2])[0])  # settled: the flare
    with pytest.raises(ConfigError, match="landing_gate"):
        PIConfig(landing_gate=1)
    with pytest.raises(ConfigError, match="gate_approach_s"):
        PIConfig(gate_approach_s=0.0)
    # with a faster approach the PI flies it above the gate, as the agent does
    fast = load_run_config(registry, {}, {}, {"train": {"method": "robust", "method_options": {
        "landing_gate": True, "gate_approach_s": 14.0}}})
    pi_cfg = runlib.beside_agent(PIConfig(), fast)
    assert pi_cfg.gate_approach_s == 14.0 and pi_cfg.vertical_law == "paper"
    pi = registry.build("controller", "pi", pi_cfg, case=fast.case, n_envs=1, vehicle=fast.body)
    high = landing.RelativeState(np.array([[0.0, 0.0, -1.5]]), np.zeros((1, 3)), np.zeros((1, 3)), np.zeros(1),
                                 np.zeros(1))
    pi(high, landing.Setpoints.hold(1, -0.1, 0.0))
    assert pi.velocity_setpoint_m_s[0, 2] == pytest.approx(setpoint_law(fast).v_descent_m_s)  # 0.138 m/s, not 0.1


def rel_moving(h_m, p_xy, v_xy, law):
    """A relative state h_m above the touchdown height, platform minus vehicle p_xy (m), v_xy (m/s)."""
    z = -(h_m + law.touchdown_height_m)
    return landing.RelativeState(np.array([[p_xy[0], p_xy[1], z]]), np.array([[v_xy[0], v_xy[1], 0.0]]),
                                 np.zeros((1, 3)), np.zeros(1), np.zeros(1))


def test_the_capture_flies_the_pis_cascade_below_its_height_and_the_agent_above():
    law = SetpointLaw.derived(SIM, attitude_mean_samples=1, flare=False, capture_height_m=0.4)
    assert law.captures and not law.is_paper and not law.sets_vertical  # the vertical stays the loop's
    kv = law.capture_velocity_gain_rad_per_m_s
    assert math.degrees(kv) == pytest.approx(8.0) and law.capture_position_gain_per_s == 3.0  # the PI's gains
    for h, captured in ((0.3, True), (0.5, False)):
        ctrl = AgentController(Scripted([0, 0]), OneCell(), SIM, 1, law)  # the agent: pitch +1 (7.1 deg), roll +1
        # the platform 0.05 m ahead and 0.02 m to the left, moving ahead at 0.1 m/s relative to the vehicle
        out = ctrl(rel_moving(h, (0.05, 0.02), (0.1, 0.0), law), landing.Setpoints.hold(1, -0.1, 0.0))
        if captured:  # the PI's signs: a platform ahead pitches up, one to the left rolls negative
            assert out.pitch_rad[0] == pytest.approx(kv * (0.1 + 3.0 * 0.05))
            assert out.roll_rad[0] == pytest.approx(-kv * 3.0 * 0.02)
        else:
            assert out.pitch_rad[0] == pytest.approx(SIM.pitch_grid_rad[SIM.n_theta + 1])
        assert out.v_z_m_s[0] == -0.1
    # a large error: the tilt bounded by the level-off's 14 deg, the direction kept
    ctrl = AgentController(Scripted([2, 2]), OneCell(), SIM, 1, law)
    out = ctrl(rel_moving(0.1, (1.0, 1.0), (2.0, 0.0), law), landing.Setpoints.hold(1, -0.1, 0.0))
    assert math.degrees(math.hypot(out.pitch_rad[0], out.roll_rad[0])) == pytest.approx(14.0)
    assert out.pitch_rad[0] / out.roll_rad[0] == pytest.approx(-(2.0 + 3.0) / 3.0)


def test_the_capture_at_its_own_rate_reads_every_tick_while_the_agent_decides_at_its_own():
    """capture_rate_hz = 100: the controller ticks at 100 Hz, the agent decides 23 times in a
    second of the controller's time (f_ag 22.9 Hz) with its set-point held between, and below
    the capture height every tick's attitude is the capture law on that tick's observation."""
    law = SetpointLaw.derived(SIM, attitude_mean_samples=1, flare=False, capture_height_m=0.4, capture_rate_hz=100.0)
    agent = Scripted([0, 1] * 100)  # pitch +1, roll -1 each decision
    ctrl = AgentController(agent, OneCell(), SIM, 1, law)
    assert ctrl.rate_hz == 100.0 and ctrl.agent_rate_hz == SIM.f_ag_hz
    ctrl.reset(np.ones(1, dtype=bool))
    pitches = []
    for k in range(100):  # above the capture height: the agent's grid values, held between decisions
        out = ctrl(rel_moving(1.0, (0.0, 0.0), (0.0, 0.0), law), landing.Setpoints.hold(1, -0.1, 0.0))
        pitches.append(out.pitch_rad[0])
        assert out.v_z_m_s[0] == -0.1
    decisions = (200 - len(agent.actions)) // 2
    assert decisions == math.ceil(SIM.f_ag_hz)  # 23 decisions in 1 s, at ticks 0, 5, 9, 14, ...
    assert pitches[0] == pytest.approx(SIM.pitch_grid_rad[SIM.n_theta + 1])
    assert pitches[1:5] == [pitches[0]] * 4  # held until the next decision 43.7 ms later
    ticks = {math.ceil(k * 100.0 / SIM.f_ag_hz - 1e-7) for k in range(decisions)}
    changed = {i for i in range(1, 100) if pitches[i] != pitches[i - 1]}
    assert changed and changed <= ticks  # the set-point moves on decision ticks only
    kv = law.capture_velocity_gain_rad_per_m_s
    for vx in (0.1, -0.2, 0.05):  # below it: each tick follows that tick's observation
        out = ctrl(rel_moving(0.2, (0.0, 0.0), (vx, 0.0), law), landing.Setpoints.hold(1, -0.1, 0.0))
        assert out.pitch_rad[0] == pytest.approx(kv * vx)
    at_agent_rate = AgentController(Scripted([0, 1] * 10), OneCell(), SIM, 1,
                                    dataclasses.replace(law, capture_rate_hz=0.0))
    assert at_agent_rate.rate_hz == SIM.f_ag_hz
    with pytest.raises(ConfigError, match="capture_rate_hz = 10 is below the agent's 22.9 Hz"):
        AgentController(Scripted([]), OneCell(), SIM, 1, dataclasses.replace(law, capture_rate_hz=10.0))


def test_the_capture_from_the_mean_of_k_ticks_changes_every_k_ticks_and_averages_the_noise_away():
    """capture_mean_samples = 4 at 100 Hz: below the capture height the attitude set-point is the
    capture law on the mean of the last four ticks' observations, recomputed on every fourth tick
    and held between; alternating sensor noise of +-0.2 m/s cancels in it, the position is
    advanced to the middle of the hold by the mean velocity and the velocity by the flown
    set-point's acceleration, and a reset starts the window afresh."""
    law = SetpointLaw.derived(SIM, attitude_mean_samples=1, flare=False, capture_height_m=0.4, capture_rate_hz=100.0,
                              capture_mean_samples=4)
    kv, kp = law.capture_velocity_gain_rad_per_m_s, law.capture_position_gain_per_s
    ctrl = AgentController(Scripted([2, 2] * 100), OneCell(), SIM, 1, law)
    ctrl.reset(np.ones(1, dtype=bool))
    pitches = []
    for k in range(12):  # the platform closes at 0.1 m/s ahead, observed with +-0.2 m/s of noise
        x = 0.05 + 0.1 * k / 100.0
        out = ctrl(rel_moving(0.2, (x, 0.0), (0.1 + 0.2 * (-1) ** k, 0.0), law), landing.Setpoints.hold(1, -0.1, 0.0))
        pitches.append(out.pitch_rad[0])
    assert pitches[:3] == [SIM.pitch_grid_rad[SIM.n_theta]] * 3  # no capture before its first window is full
    for start in (3, 7, 11):  # the mean of ticks start-3..start (1.5 ticks old), advanced 3 ticks to
        # the middle of its hold: the position by the velocity, the velocity by the acceleration
        # of the set-point flown over the window (level in the first: the agent's; then the
        # capture's held one)
        x_mean, ahead = 0.05 + 0.1 * (start - 1.5) / 100.0, 0.03
        a = -9.81 * math.tan(pitches[start - 1])
        x_c, v_c = x_mean + 0.1 * ahead + 0.5 * a * ahead ** 2, 0.1 + a * ahead
        assert pitches[start] == pytest.approx(kv * (v_c + kp * x_c))
    assert pitches[4:7] == [pitches[3]] * 3 and pitches[8:11] == [pitches[7]] * 3  # held between
    per_tick = AgentController(Scripted([2, 2] * 10), OneCell(), SIM, 1, dataclasses.replace(law, capture_mean_samples=1))
    out = per_tick(rel_moving(0.2, (0.05, 0.0), (0.3, 0.0), law), landing.Setpoints.hold(1, -0.1, 0.0))
    assert out.pitch_rad[0] == pytest.approx(kv * (0.3 + kp * 0.05))  # 1: the tick's own observation, noise and all
    ctrl.reset(np.ones(1, dtype=bool))
    out = ctrl(rel_moving(0.2, (0.0, 0.0), (0.3, 0.0), law), landing.Setpoints.hold(1, -0.1, 0.0))
    assert out.pitch_rad[0] == SIM.pitch_grid_rad[SIM.n_theta]  # after a reset: nothing held over
    with pytest.raises(ConfigError, match="capture_mean_samples = 0 must be an integer in 1..100"):
        dataclasses.replace(law, capture_mean_samples=0)


def test_the_capture_is_the_robust_methods_and_an_option_of_the_others_beyond_the_paper(registry):
    law = setpoint_law(load_run_config(registry, {}, {}, {"train": {"method": "ensemble",
                                                                    "method_options": {"capture": True}}}))
    assert law.captures and law.capture_height_m == 0.4 and not law.levels and not law.gated
    assert law.attitude_mean_samples == 1  # the ensemble method's own: only the robust one averages
    # the robust method's gains: the earlier 12 deg per m/s and 3 /s's natural frequency, better damped
    assert math.degrees(law.capture_velocity_gain_rad_per_m_s) == pytest.approx(18.0)
    assert law.capture_position_gain_per_s == 2.0
    assert law.capture_rate_hz == 100.0  # recomputed at the sensing rate, the agent at its own
    omega = math.sqrt(9.81 * law.capture_velocity_gain_rad_per_m_s * law.capture_position_gain_per_s)
    assert omega == pytest.approx(math.sqrt(9.81 * math.radians(12.0) * 3.0), rel=0.01)
    assert math.sqrt(9.81 * law.capture_velocity_gain_rad_per_m_s / law.capture_position_gain_per_s) / 2 > 0.6
    tuned = setpoint_law(load_run_config(registry, {}, {}, {"train": {"method": "robust", "method_options": {
        "capture_velocity_gain_deg_per_m_s": 12.0, "capture_position_gain_per_s": 3.0}}}))
    assert math.degrees(tuned.capture_velocity_gain_rad_per_m_s) == pytest.approx(12.0)
    assert tuned.capture_position_gain_per_s == 3.0
    with pytest.raises(ConfigError, match="capture_rate_hz = 5.0 must be 0 .the agent's rate. or in .10, 1000. Hz"):
        load_run_config(registry, {}, {}, {"train": {"method": "robust", "method_options": {"capture_rate_hz": 5}}})
    assert law.capture_mean_samples == 5  # the default: every fifth tick, from the mean of five
    meaned = setpoint_law(load_run_config(registry, {}, {}, {"train": {"method": "robust", "method_options": {
        "capture_mean_samples": 5}}}))
    assert meaned.capture_mean_samples == 5 and meaned.capture_rate_hz == 100.0
    with pytest.raises(ConfigError, match=r"^train.method_options.capture_mean_samples must be an integer, got 2.5$"):
        load_run_config(registry, {}, {}, {"train": {"method": "robust", "method_options": {"capture_mean_samples": 2.5}}})
    with pytest.raises(ConfigError, match=r"^train.method_options: capture_mean_samples = 0 must be an integer in 1..100"):
        load_run_config(registry, {}, {}, {"train": {"method": "robust", "method_options": {"capture_mean_samples": 0}}})
    with pytest.raises(ConfigError, match=r"^train.method_options: capture_position_gain_per_s = 0.0 must be in \(0, 100\] per second$"):
        load_run_config(registry, {}, {}, {"train": {"method": "robust",
                                                     "method_options": {"capture_position_gain_per_s": 0}}})
    paper = load_run_config(registry, {}, {}, {"train": {"method": "paper", "method_options": {"capture": True}}})
    assert setpoint_law(paper) is PAPER_LAW
    with pytest.raises(ConfigError, match="capture_height_m"):
        load_run_config(registry, {}, {}, {"train": {"method": "robust", "method_options": {"capture_height_m": 0}}})
    with pytest.raises(ConfigError, match="capture must be true or false, got 'yes'"):
        load_run_config(registry, {}, {}, {"train": {"method": "robust", "method_options": {"capture": "yes"}}})


def test_heave_tracking_descends_relative_to_a_heaving_deck():
    """With heave tracking the vertical set-point converges to the deck's vertical speed less the
    law's descent: the closing speed becomes the paper's 0.1 m/s whatever the deck does."""
    law = SetpointLaw.derived(SIM, attitude_mean_samples=1, flare=False, heave_gain=0.2)
    assert law.tracks_heave and law.sets_vertical and not law.is_paper
    for v_deck in (0.5, -0.4, 0.0):
        ctrl = AgentController(Scripted([2] * 400), OneCell(), SIM, 1, law)
        sp = landing.Setpoints.hold(1, -0.1, 0.0)
        for _ in range(200):  # the vehicle flies its set-point: closing = v_deck - v_z
            closing = v_deck - sp.v_z_m_s[0]
            obs = landing.RelativeState(np.array([[0.0, 0.0, -(1.0 + law.touchdown_height_m)]]),
                                        np.array([[0.0, 0.0, closing]]), np.zeros((1, 3)), np.zeros(1), np.zeros(1))
            sp = ctrl(obs, sp)
        assert sp.v_z_m_s[0] == pytest.approx(v_deck - 0.1, abs=1e-6)
    opt = setpoint_law(load_run_config(landing.registry.build_registry(), {}, {}, {"train": {
        "method": "robust", "method_options": {"heave_tracking": True}}}))
    assert opt.tracks_heave and opt.heave_gain == 0.2 and opt.captures  # beside the robust law's capture
    with pytest.raises(ConfigError, match="heave_gain"):
        load_run_config(landing.registry.build_registry(), {}, {}, {"train": {
            "method": "robust", "method_options": {"heave_gain": 2.0}}})


def test_the_deck_approach_reaches_its_height_in_time_for_the_papers_descent_to_land_in_the_trial(registry):
    """Above the approach height the closing speed is at least what reaches it by t_max_eval -
    (its height at the paper's 0.1 m/s) - 1.5 s; at the paper's 2.5 m start that is below 0.1 m/s
    (the paper's descent unchanged), from a high start over a deck's trough it is faster, and the
    PI beside the agent flies the same approach."""
    law = SetpointLaw.derived(SIM, attitude_mean_samples=1, flare=False, approach_height_m=1.0)
    assert law.approaches and law.sets_vertical and not law.is_paper
    assert law.approach_until_s == pytest.approx(23.0 - 1.0 / 0.1 - 1.5)
    start = SIM.z_init_eval_m - law.touchdown_height_m  # the paper's start over the touchdown height
    z = lambda h: np.array([[0.0, 0.0, -(h + law.touchdown_height_m)]])  # noqa: E731
    zero = np.zeros((1, 3))
    assert law.vertical(np.full(1, -0.1), z(start), zero, np.zeros(1))[0] == pytest.approx(-0.1)
    high = law.vertical(np.full(1, -0.1), z(3.0), zero, np.zeros(1))[0]
    assert high == pytest.approx(-(3.0 - 1.0) / 11.5)  # 0.17 m/s: at 1 m after 11.5 s
    assert law.vertical(np.full(1, -0.1), z(0.8), zero, np.full(1, 20.0))[0] == pytest.approx(-0.1)  # below: the law's
    assert law.vertical(np.full(1, -0.1), z(2.0), zero, np.full(1, 12.0))[0] == pytest.approx(-0.5)  # late: the bound
    robust = load_run_config(registry, {}, {}, {"train": {"method": "robust", "method_options": {
        "heave_tracking": True, "deck_approach_height_m": 1.0}}})
    assert setpoint_law(robust).approach_until_s == pytest.approx(law.approach_until_s)
    pi_cfg = runlib.beside_agent(PIConfig(), robust)
    assert pi_cfg.deck_approach_height_m == 1.0
    assert runlib.beside_agent(PIConfig(), load_run_config(registry, {}, {}, {"train": {"method": "robust"}})
                               ).deck_approach_height_m == 0.0
    pi = registry.build("controller", "pi", pi_cfg, case=robust.case, n_envs=1, vehicle=robust.body)
    pi(landing.RelativeState(z(3.0), zero, zero, np.zeros(1), np.zeros(1)), landing.Setpoints.hold(1, -0.1, 0.0))
    assert pi.velocity_setpoint_m_s[0, 2] == pytest.approx(-high)  # closing at the agent's approach speed
    with pytest.raises(ConfigError, match="deck_approach_height_m"):
        PIConfig(deck_approach_height_m=-1.0)
    with pytest.raises(ConfigError, match="deck_approach_height_m"):
        load_run_config(registry, {}, {}, {"train": {"method": "robust", "method_options": {
            "deck_approach_height_m": 20.0}}})


def test_a_high_start_lands_within_the_trial_with_the_deck_approach_and_times_out_without(registry):
    """The PI from 3.6 m over a level deck: 3.2 m to descend at 0.1 m/s is 32 s, past the trial's
    23 s; with the deck approach it lands, before the trial's end."""
    import dataclasses

    from landing.scenarios import scenario_from_table

    cfg = load_run_config(registry, {}, {"controller": "pi"}, {"eval": {"trials": 2, "batch": 2, "noise": "none"}})
    high = scenario_from_table(registry, cfg.case, {"name": "high", "motion": "static", "start_height_m": 3.6}, 0)
    name, _ = cfg.component("controller")
    got = {}
    for h in (0.0, 1.0):
        res = runlib.evaluate_controller(registry, cfg, name, PIConfig(deck_approach_height_m=h), [high],
                                         dataclasses.replace(cfg.eval, touchdown=None), 3)
        got[h] = res["metrics"]["high"]["noiseless"]
    assert got[0.0]["success_rate"] == 0.0 and got[0.0]["timeouts"] == 2
    assert got[1.0]["success_rate"] == 1.0 and got[1.0]["time_to_touchdown_s"] < 23.0


def test_the_agent_flies_the_deck_approach_from_its_observed_height():
    """The agent's controller (not only the law): from 3 m over the touchdown height its first
    vertical set-point is the approach's, not the paper's 0.1 m/s."""
    law = SetpointLaw.derived(SIM, attitude_mean_samples=1, flare=False, approach_height_m=1.0)
    ctrl = AgentController(Scripted([2] * 10), OneCell(), SIM, 1, law)
    obs = landing.RelativeState(np.array([[0.0, 0.0, -(3.0 + law.touchdown_height_m)]]), np.zeros((1, 3)),
                                np.zeros((1, 3)), np.zeros(1), np.zeros(1))
    sp = ctrl(obs, landing.Setpoints.hold(1, -0.1, 0.0))
    assert sp.v_z_m_s[0] == pytest.approx(-(3.0 - 1.0) / 11.5)


def _body_axis(pitch, roll):
    return np.stack([np.sin(pitch), -np.sin(roll) * np.cos(pitch), np.cos(roll) * np.cos(pitch)])


def _deck_normal(pitch, roll):
    return np.stack([np.sin(pitch) * np.cos(roll), -np.sin(roll), np.cos(pitch) * np.cos(roll)])


def test_the_deck_tilt_bound_turns_the_set_point_toward_the_decks_normal_to_the_limit():
    """A set-point past the limit from the deck's normal ends exactly at the limit, on the great
    circle from it to the normal; one within is unchanged; a level set-point over a 15 deg deck
    leans 1 deg toward its normal (the 14 deg limit), by half of that with half the bound."""
    from landing.learning.descent import bound_deck_tilt

    rng = np.random.default_rng(0)
    p, r, dp, dr = (rng.uniform(-0.45, 0.45, 2000) for _ in range(4))
    limit = math.radians(14.0)
    bp, br = bound_deck_tilt(p, r, dp, dr, limit)
    b, n, v = _body_axis(p, r), _deck_normal(dp, dr), _body_axis(bp, br)
    before = np.arccos(np.clip(np.sum(b * n, axis=0), -1, 1))
    after = np.arccos(np.clip(np.sum(v * n, axis=0), -1, 1))
    over = before > limit
    assert 200 < over.sum() < 1800  # both kinds drawn
    assert np.allclose(after[over], limit, atol=1e-9)
    assert np.array_equal(bp[~over], p[~over]) and np.array_equal(br[~over], r[~over])
    assert np.allclose(np.einsum("ij,ij->j", np.cross(b.T, n.T).T, v)[over], 0.0, atol=1e-9)  # on their plane
    lp, lr = bound_deck_tilt(np.zeros(1), np.zeros(1), np.full(1, math.radians(15.0)), np.zeros(1), limit)
    assert math.degrees(lp[0]) == pytest.approx(1.0) and lr[0] == pytest.approx(0.0)
    hp, _ = bound_deck_tilt(np.zeros(1), np.zeros(1), np.full(1, math.radians(15.0)), np.zeros(1), limit, 0.5)
    assert math.degrees(hp[0]) == pytest.approx(0.5)
    half = bound_deck_tilt(p, r, dp, dr, limit, 0.5)
    mid = np.arccos(np.clip(np.sum(_body_axis(*half) * n, axis=0), -1, 1))
    assert np.allclose(mid[over], (before[over] + limit) / 2, atol=1e-9)  # half the excess turned
    assert np.allclose(bound_deck_tilt(p, r, dp, dr, limit, 0.0)[0], p, atol=1e-12)  # none: unchanged


def test_the_deck_tilt_bound_acts_below_its_height_on_a_tilted_deck_only(registry):
    """The law bounds the set-point below 0.05 m over the touchdown height where the observation
    carries a deck attitude, never above it or over a level deck (no deck attitude observed); the
    robust method's default and an option of the others, never the paper's; the PI beside the
    agent bounds alike."""
    law = SetpointLaw.derived(SIM, attitude_mean_samples=1, flare=False, deck_tilt=True)
    # the 15 deg clean limit less 2 deg (the attitude at contact past the bounded set-point)
    assert law.bounds_deck_tilt and law.deck_tilt_rad == pytest.approx(math.radians(13.0))
    deck = math.radians(15.0)

    def obs(h, tilted=True, closing=0.1, offset=0.0):
        z = np.array([[offset, 0.0, -(h + law.touchdown_height_m)]])
        extra = (np.full(1, closing), np.zeros(1), np.full(1, deck)) if tilted else ()
        return landing.RelativeState(z, np.zeros((1, 3)), np.zeros((1, 3)), np.zeros(1), np.zeros(1), *extra)

    level = (np.zeros(1), np.zeros(1))
    assert math.degrees(law.deck_tilt(*level, obs(0.03))[0][0]) == pytest.approx(2.0)
    # the surface under the vehicle falling away (closing below 0.05 m/s): no lean toward the
    # normal asked, and none away from level allowed (a pitch of -5 deg is 20 deg from the normal)
    assert law.deck_tilt(*level, obs(0.03, closing=0.02))[0][0] == 0.0
    away = law.deck_tilt(np.full(1, math.radians(-5.0)), np.zeros(1), obs(0.03, closing=0.02))[0][0]
    assert away == pytest.approx(0.0, abs=1e-12)
    assert law.deck_tilt(*level, obs(0.08))[0][0] == 0.0
    # off the deck's centre it yields to the capture: in full to 0.15 m, half at 0.2 m, none past 0.25 m
    for offset, lean in ((0.1, 2.0), (-0.15, 2.0), (0.2, 1.0), (0.25, 0.0), (0.4, 0.0)):
        assert math.degrees(law.deck_tilt(*level, obs(0.03, offset=offset))[0][0]) == pytest.approx(lean, abs=1e-9)
    with pytest.raises(ConfigError, match="deck_tilt_yield_to_m = 0.1 must exceed deck_tilt_yield_from_m = 0.15"):
        dataclasses.replace(law, deck_tilt_yield_to_m=0.1)
    assert law.deck_tilt(*level, obs(0.03, tilted=False))[0][0] == 0.0
    on = load_run_config(registry, {}, {}, {"train": {"method": "robust", "method_options": {"deck_tilt": True}}})
    assert setpoint_law(on).bounds_deck_tilt
    paper = {"train": {"method": "paper", "method_options": {"deck_tilt": True}}}
    assert not setpoint_law(load_run_config(registry, {}, {}, paper)).bounds_deck_tilt
    assert runlib.beside_agent(PIConfig(), on).deck_tilt is True
    default = load_run_config(registry, {}, {}, {"train": {"method": "robust"}})
    assert setpoint_law(default).bounds_deck_tilt  # the robust method's default since it yields
    off = load_run_config(registry, {}, {}, {"train": {"method": "robust", "method_options": {"deck_tilt": False}}})
    assert not setpoint_law(off).bounds_deck_tilt
    assert runlib.beside_agent(PIConfig(), off).deck_tilt is False
    ensemble = load_run_config(registry, {}, {}, {"train": {"method": "ensemble"}})
    assert not setpoint_law(ensemble).bounds_deck_tilt  # the other methods: an option
    with pytest.raises(ConfigError, match="deck_tilt"):
        load_run_config(registry, {}, {}, {"train": {"method": "robust", "method_options": {"deck_tilt": "yes"}}})
    with pytest.raises(ConfigError, match="deck_tilt_height_m"):
        PIConfig(deck_tilt_height_m=0.0)


def test_with_the_capture_from_the_mean_the_bounds_yield_reads_the_means_position_not_the_ticks_noise():
    """A vehicle centred over a deck pitched 15 deg, 0.03 m above its touchdown height, observed
    with +-0.3 m of alternating position noise: each tick's offset (0.3 m) is past the yield
    (0.25 m), the mean of five's (0.06 m) is not. With the capture from the mean of five the
    bound holds the set-point inside its 13 deg cone about the deck's normal on every tick; read
    on a tick's offset it would let the capture lean the vehicle past the 15 deg clean limit."""
    law = SetpointLaw.derived(SIM, attitude_mean_samples=1, flare=False, capture_height_m=0.4, capture_rate_hz=100.0,
                              capture_mean_samples=5, deck_tilt=True)
    deck, n = math.radians(15.0), _deck_normal(math.radians(15.0), 0.0)

    def obs(k):
        z = -(0.03 + law.touchdown_height_m)
        # the platform drifting back at 0.2 m/s: the capture leans the vehicle back, away from the deck
        rel = landing.RelativeState(np.array([[0.3 * (-1) ** k, 0.0, z]]), np.array([[-0.2, 0.0, 0.0]]),
                                    np.zeros((1, 3)), np.zeros(1), np.zeros(1), np.full(1, 0.1), np.zeros(1),
                                    np.full(1, deck))
        return rel

    ctrl = AgentController(Scripted([2, 2] * 100), OneCell(), SIM, 1, law)
    ctrl.reset(np.ones(1, dtype=bool))
    angles = []
    for k in range(15):
        out = ctrl(obs(k), landing.Setpoints.hold(1, -0.1, 0.0))
        angles.append(math.degrees(np.arccos(np.sum(_body_axis(out.pitch_rad, out.roll_rad)[:, 0] * n))))
    assert max(angles[4:]) == pytest.approx(13.0)  # from the first mean on: at the cone's edge
    held = ctrl._capture[:2, 0]
    each_tick = law.deck_tilt(held[:1], held[1:], obs(0))  # the same set-point bounded on a tick's offset
    assert math.degrees(np.arccos(np.sum(_body_axis(*each_tick)[:, 0] * n))) > 15.0  # past the clean limit


def test_on_a_15_degree_incline_the_deck_tilt_bound_lands_inside_the_tilt_limit(registry):
    """The PI onto a static deck pitched 15 deg: landing level it touches at the deck's 15 deg,
    the clean tilt limit; with the bound it touches near 13 deg, every landing clean, and the
    lean toward the normal costs no horizontal speed a pilot would notice."""
    from landing.scenarios import scenario_from_table

    cfg = load_run_config(registry, {}, {"controller": "pi"}, {"eval": {"trials": 4, "batch": 4, "noise": "none"}})
    deck = scenario_from_table(registry, cfg.case, {"name": "incline-15", "motion": "incline", "pitch_deg": 15.0}, 0)
    name, _ = cfg.component("controller")
    got = {}
    for bound in (False, True):
        res = runlib.evaluate_controller(registry, cfg, name, PIConfig(deck_tilt=bound), [deck], cfg.eval, 3)
        got[bound] = res["metrics"]["incline-15"]["noiseless"]
    assert got[False]["success_rate"] == got[True]["success_rate"] == 1.0
    assert got[False]["tilt_deg"]["median"] > 14.8
    assert got[True]["tilt_deg"]["p95"] < 14.6 and got[True]["clean_rate"] == 1.0
    assert got[True]["v_horizontal_m_s"]["p95"] < 0.25


def test_a_deep_agents_attitude_is_bounded_near_a_tilted_deck_as_the_tables_are():
    """A continuous-action agent (``PolicyController``, the sb3 plugin's) flown with the robust law:
    its set-point 5 deg away from level over a deck pitched 15 deg is turned to 13 deg from the
    deck's normal below the bound's height (a lean of 2 deg toward it), and left as it is above."""
    from landing.learning.controller import PolicyController

    class Tilted:
        def continuous_actions(self, obs):
            return np.tile([0.0, -math.radians(5.0) / SIM.theta_max_rad], (len(obs), 1))  # roll 0, pitch -5 deg

    law = SetpointLaw.derived(SIM, attitude_mean_samples=1, flare=False, deck_tilt=True)
    ctrl = PolicyController(Tilted(), SIM, 1, law)

    def obs(h):
        z = np.array([[0.0, 0.0, -(h + law.touchdown_height_m)]])
        return landing.RelativeState(z, np.zeros((1, 3)), np.zeros((1, 3)), np.zeros(1), np.zeros(1),
                                     np.full(1, 0.1), np.zeros(1), np.full(1, math.radians(15.0)))

    low = ctrl(obs(0.03), landing.Setpoints.hold(1, -0.1, 0.0))
    assert math.degrees(low.pitch_rad[0]) == pytest.approx(2.0) and low.roll_rad[0] == pytest.approx(0.0)
    high = ctrl(obs(0.5), landing.Setpoints.hold(1, -0.1, 0.0))
    assert math.degrees(high.pitch_rad[0]) == pytest.approx(-5.0)
