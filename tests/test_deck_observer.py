"""The observer on a tilted deck (issue 22, item 3's observation): the relative velocity along
the deck's normal and the deck's roll and pitch in the stability frame, through the same drops
and latency as the rest of the sample; level decks leave the sample as it was."""

from __future__ import annotations

import math

import numpy as np
import pytest
from landing.types import PlatformState, VehicleState
from landing.vehicle.observer import Observer, ObserverConfig, deck_observation

TOP, HALF = 0.305, 0.5


def rolled_deck(n: int, roll_deg: float, omega_x: float = 0.0, heave_v: float = 0.0) -> PlatformState:
    h = math.radians(roll_deg) / 2
    q = np.tile([math.cos(h), math.sin(h), 0.0, 0.0], (n, 1))
    v = np.zeros((n, 3))
    v[:, 2] = heave_v
    w = np.zeros((n, 3))
    w[:, 0] = omega_x
    return PlatformState(np.zeros((n, 3)), v, np.zeros((n, 3)), q, w)


def vehicle(n: int, yaw_deg: float, v_z: float, y: float = 0.0) -> VehicleState:
    vs = VehicleState.at_rest(np.tile([0.0, y, 1.0], (n, 1)), math.radians(yaw_deg))
    vs.velocity_m_s[:, 2] = v_z
    return vs


def test_the_decks_roll_and_pitch_are_seen_from_the_stability_frame() -> None:
    deck = rolled_deck(2, 10.0)
    two = VehicleState.at_rest(np.tile([0.0, 0.0, 1.0], (2, 1)), np.radians([0.0, 90.0]))
    obs = deck_observation(two, deck, TOP, HALF)
    # heading along x the world-x roll is a roll; heading along y it is a pitch (nose down)
    assert obs[0, 1:3] == pytest.approx([math.radians(10.0), 0.0], abs=1e-12)
    assert obs[1, 1:3] == pytest.approx([0.0, -math.radians(10.0)], abs=1e-12)


def test_the_normal_relative_velocity_counts_the_decks_heave_and_rotation() -> None:
    # descending at 1 m/s onto a deck tilted 10 degrees that heaves up at 0.5 m/s and rolls at
    # 0.4 rad/s, over the deck point at y = 0.3: its surface there moves with v_o + omega x r
    deck = rolled_deck(1, 10.0, omega_x=0.4, heave_v=0.5)
    obs = deck_observation(vehicle(1, 0.0, -1.0, y=0.3), deck, TOP, HALF)
    n = np.array([0.0, -math.sin(math.radians(10)), math.cos(math.radians(10))])
    R = np.array([[1, 0, 0], [0, math.cos(math.radians(10)), -math.sin(math.radians(10))],
                  [0, math.sin(math.radians(10)), math.cos(math.radians(10))]])
    # the exact foot: the vehicle's centre projected onto the top along the normal
    local = R.T @ np.array([0.0, 0.3, 1.0])
    foot_d = np.array([local[0], local[1], TOP])
    v_deck = np.array([0.0, 0.0, 0.5]) + np.cross([0.4, 0.0, 0.0], R @ foot_d)
    assert obs[0, 0] == pytest.approx((v_deck - [0.0, 0.0, -1.0]) @ n, rel=1e-12)
    assert obs[0, 0] > 1.0  # closing faster than its own descent: the deck comes up to meet it


def test_the_deck_observation_goes_through_the_same_drops_and_latency() -> None:
    n = 1
    obs = Observer(ObserverConfig(delay_samples=2), n, np.random.default_rng(0))
    p, v, yaw = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n)
    seen = []
    for k in range(5):
        obs.sample(p, v, yaw, 0.01 * k, np.array([[float(k), 0.1 * k, 0.0]]))
        seen.append((obs.latest.deck_velocity_normal_m_s[0], obs.latest.time_s[0]))
    # two ticks late, in step with the time stamp
    assert [s[0] for s in seen[2:]] == [0.0, 1.0, 2.0]
    assert [s[1] for s in seen[2:]] == pytest.approx([0.0, 0.01, 0.02])
    dropped = Observer(ObserverConfig(drop_probability=0.5), n, np.random.default_rng(3))
    for k in range(40):
        dropped.sample(p + k, v, yaw, 0.01 * k, np.array([[float(k), 0.0, 0.0]]))
        # whatever was delivered last, position and deck belong to the same sample
        assert dropped.latest.deck_velocity_normal_m_s[0] == dropped.latest.position_m[0, 0]
    assert dropped.samples_taken[0] < 40


def test_a_level_deck_leaves_the_observation_as_it_was() -> None:
    obs = Observer(ObserverConfig(), 1, np.random.default_rng(0))
    obs.sample(np.ones((1, 3)), np.ones((1, 3)), np.zeros(1), 0.0)
    assert obs.latest.deck_roll_rad is None and obs.latest.deck_velocity_normal_m_s is None


@pytest.mark.parametrize("vertical", [False, True])
def test_velocity_noise_reaches_the_normal_velocity_only_with_noise_vertical(vertical: bool) -> None:
    n = 400
    obs = Observer(ObserverConfig(noise_velocity_m_s=0.25, noise_vertical=vertical), n, np.random.default_rng(5))
    deck = np.zeros((n, 3))
    deck[:, 0] = 1.0
    obs.sample(np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n), 0.0, deck)
    spread = np.std(obs.latest.deck_velocity_normal_m_s)
    if vertical:
        assert spread == pytest.approx(0.25, rel=0.15)
    else:
        assert spread == 0.0 and (obs.latest.deck_velocity_normal_m_s == 1.0).all()
