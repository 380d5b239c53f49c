"""The learned vertical axis (docs/METHOD_VERTICAL.md section 10): its state, reward and
deadline, the deck heave it observes, its training on a heaving deck and its flight in the 2D
landing below the deck approach's height."""

from __future__ import annotations

import math

import numpy as np
import pytest
from landing.errors import ConfigError
from landing.learning.controller import AgentController
from landing.learning.methods import MethodConfig, setpoint_law
from landing.learning.vertical import VerticalPilot, VerticalSpec, heave_spread_m_s, load_vertical, train_vertical
from landing.plugins.agent_dq import DoubleQAgent, DQConfig
from landing.runs.config import load_run_config
from landing.runs.train_seeds import _method_hooks
from landing.types import PlatformState, RelativeState, Setpoints, VehicleState
from landing.vehicle.observer import deck_observation

SPEC = VerticalSpec(band_m=1.0, heave_scale_m_s=0.5)


def test_the_contact_reward_prefers_a_quiescent_deck_and_a_soft_contact() -> None:
    r = SPEC.reward(np.array([0.05, 0.05, 0.2, 0.05]), np.array([0.0, 0.5, 0.0, -1.5]))
    # quiescent and soft; soft on a deck heaving at sigma_w; quiescent at twice the paper's speed; heaving at 3 sigma_w
    assert r[0] > r[1] > r[2] > r[3] >= 0.0
    assert r.tolist() == pytest.approx([0.875, 0.625, 0.5, 0.375])
    # every contact earns more than a timeout's -1: waiting only pays where the heave is worth it
    assert SPEC.reward(np.array([0.5]), np.array([3.0]))[0] == pytest.approx(0.0)
    ok = SPEC.quiescent_soft(np.array([0.1, 0.1, 0.2]), np.array([0.2, 0.3, 0.0]))
    assert ok.tolist() == [True, False, False]


def test_the_state_classes_height_heave_trend_time_left_and_a_calm_deck() -> None:
    t = np.array([SPEC.deadline_s - 10.0, SPEC.deadline_s - 3.0, SPEC.deadline_s - 1.0, SPEC.deadline_s - 10.0])
    s = SPEC.states(2, np.array([0.03, 0.3, 2.0, 0.5]), np.array([0.0, 0.6, -0.6, 0.0]),
                    np.array([1.0, -1.0, 0.0, 0.0]), t, np.array([0.5, 0.5, 0.5, 0.05]))
    assert s.tolist() == [[2, 0, 2, 1, 2], [2, 3, 4, 0, 1], [2, 5, 0, 0, 0], [2, 4, 5, 0, 2]]
    assert all(int(s[:, k].max()) < SPEC.state_shape[k] for k in range(5))
    # a calm deck's state is one the heaving training deck never visits: its tables are zero there,
    # and the first action, the paper's 0.1 m/s, is what it flies
    assert SPEC.closing_m_s[0] == 0.1


def test_the_deadline_overrides_the_tables_a_decision_is_held_and_above_the_band_the_law_descends() -> None:
    agent = DoubleQAgent(DQConfig(), SPEC.state_shape, SPEC.n_actions, np.ones(SPEC.n_steps))
    agent.q_a[..., 1] = agent.q_b[..., 1] = 1.0  # tables that would hold over the deck for ever
    pilot = VerticalPilot(agent, SPEC, 3, 22.9)
    rel = RelativeState(np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3)), np.zeros(3), np.zeros(3),
                        deck_heave_m_s=np.zeros(3))
    t = np.array([SPEC.start_time_s, SPEC.deadline_s - 1.0, SPEC.start_time_s])
    c = pilot.closing(rel, np.array([0.5, 0.1, 1.5]), t)
    assert c[0] == 0.0  # the tables' hold, time to spare
    assert c[1] == max(SPEC.closing_m_s)  # 1 s left, 0.1 m to go: it goes at its fastest
    assert math.isnan(c[2])  # above the band: the law's own descent
    agent.q_a[..., 1] = agent.q_b[..., 1] = 0.0
    agent.q_a[..., 3] = agent.q_b[..., 3] = 1.0  # the tables now say go: the decision is held 0.2 s first
    held = [pilot.closing(rel, np.array([0.5, 0.1, 1.5]), t)[0] for _ in range(SPEC.decision_steps(22.9))]
    assert held[:SPEC.decision_steps(22.9) - 1] == [0.0] * (SPEC.decision_steps(22.9) - 1) and held[-1] == 0.2


def test_a_platform_that_does_not_heave_and_a_missing_approach_are_refused_with_the_fix() -> None:
    with pytest.raises(ConfigError, match=r"does not heave.*--platform ship:sea_state=4"):
        VerticalSpec(band_m=1.0, heave_scale_m_s=0.0)
    with pytest.raises(ConfigError, match="deck_approach_height_m = 1.0"):
        MethodConfig(vertical_agent=True)
    with pytest.raises(ConfigError, match="true or false"):
        MethodConfig(vertical_agent="yes", deck_approach_height_m=1.0)  # type: ignore[arg-type]


def test_the_observer_reports_the_decks_own_heave() -> None:
    q = np.tile([math.cos(0.05), math.sin(0.05), 0.0, 0.0], (1, 1))
    v = np.array([[0.0, 0.0, 0.7]])
    deck = PlatformState(np.zeros((1, 3)), v, np.zeros((1, 3)), q, np.zeros((1, 3)))
    vs = VehicleState.at_rest(np.array([[0.0, 0.0, 1.5]]), 0.0)
    vs.velocity_m_s[:, 2] = -0.2
    obs = deck_observation(vs, deck, 0.305, 0.5)
    assert obs.shape == (1, 4) and obs[0, 3] == pytest.approx(0.7)  # the deck's, not the relative speed


@pytest.fixture
def ship_run(registry):
    data = {"case_overrides": {"z_init_train_m": 3.3, "z_init_eval_m": 3.3},
            "train": {"method": "robust", "method_options": {"heave_tracking": True, "deck_approach_height_m": 1.0,
                                                             "vertical_agent": True}}}
    return load_run_config(registry, data, {"platform": "ship:sea_state=4"}, {})


def test_training_on_a_heaving_deck_lands_every_episode_and_the_tables_fly_below_the_band(registry, ship_run,
                                                                                            tmp_path) -> None:
    cfg = ship_run
    law = setpoint_law(cfg)
    name, plat_cfg = cfg.component("platform")
    probe = registry.build("platform_motion", name, plat_cfg, n_envs=8, case=cfg.case)
    sigma = heave_spread_m_s(probe, 8, horizon_s=120.0)
    assert 0.2 < sigma < 1.0  # sea state 4's deck heaves at about half a metre per second
    spec = VerticalSpec.from_json({**VerticalSpec.derived(cfg.case, law, sigma).to_json(), "max_episodes_per_step": 40})
    agent = DoubleQAgent(DQConfig(cut_bootstrap_on_done=True), spec.state_shape, spec.n_actions, np.ones(spec.n_steps),
                         meta={"case": cfg.case.name, "vertical_spec": spec.to_json()})
    rows: list[dict] = []
    rec = train_vertical(_method_hooks(registry, cfg)["make_vehicle"], cfg.case, law, agent, spec, seed=0, n_envs=8,
                         on_episode=rows.append)
    assert rec["episodes_per_step"] == [40, 40, 40] and rec["capped"]
    # the deadline holds: every episode ends on the deck, none times out
    assert rows and all(r["touched"] for r in rows)
    assert all(0.0 < r["closing_m_s"] < 0.5 for r in rows)  # within the clean limit into the deck
    agent.save(tmp_path / "vertical.npz")
    loaded, spec2 = load_vertical(DoubleQAgent, tmp_path)
    assert spec2 == spec and np.array_equal(loaded.q_a, agent.q_a)

    class Lateral:  # a horizontal agent that never moves its set-point
        vertical = (loaded, spec2)

        def greedy(self, states):
            return np.full(len(states), 2)

    disc = registry.build("discretizer", *cfg.component("discretizer"), case=cfg.case)
    ctrl = AgentController(Lateral(), disc, cfg.case, 2, law)
    assert ctrl.vertical is not None
    ctrl.reset(np.ones(2, dtype=bool))
    ctrl.time_s[:] = spec.deadline_s - 0.8  # no time left to wait: the pilot goes
    z = -(law.touchdown_height_m + np.array([0.1, 2.0]))  # 0.1 m over the deck, and 2 m over it
    rel = RelativeState(np.stack([np.zeros(2), np.zeros(2), z], axis=1), np.zeros((2, 3)), np.zeros((2, 3)),
                        np.zeros(2), np.zeros(2), deck_heave_m_s=np.zeros(2))
    out = ctrl(rel, Setpoints.hold(2, 0.0, 0.0))
    assert out.v_z_m_s[0] < 0  # it closes on the deck
    assert out.v_z_m_s[0] == pytest.approx(law.heave_gain * (0.0 - max(spec.closing_m_s)))
