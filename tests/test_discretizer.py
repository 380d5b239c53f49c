"""The curriculum discretizer (METHOD.md 2.2-2.4), built through the registry.

Rules pinned here: a normalised observation belongs to the highest step whose closed interval
[-lim_i, +lim_i] contains it; the state's step is the minimum over p, v, a; inside step c with
limit L and goal G the cell is 0 on [-L, -G), 1 on [-G, +G], 2 on (+G, +L]; G is the next step's
limit (a: sigma_a = 0.416) for earlier steps and beta L = L / 3 (a: 0.416 / 3) for the latest one.
"""

from __future__ import annotations

import numpy as np
import pytest

import landing
from landing.registry import build_registry

CASE = landing.get_case("simulation-rpm1.6")
# the limits as the case computes them (0.8^(2i) and 0.8^i); the borders below must be consistent
# with these exact floats, because step membership is decided with them
P_LIM = CASE.p_lim.tolist()
V_LIM = CASE.v_lim.tolist()
assert P_LIM == pytest.approx([1.0, 0.64, 0.4096, 0.262144, 0.16777216], rel=1e-12)
assert V_LIM == pytest.approx([1.0, 0.8, 0.64, 0.512, 0.4096], rel=1e-12)
EPS = 1e-9


def make(case=CASE):
    return build_registry().build("discretizer", "curriculum", case=case)


def disc(d, p, v, a=0.0, pitch=3, latest=4):
    """One state (c, p_d, v_d, a_d, i_theta) from scalars."""
    return tuple(d.discretize(np.array([p], float), np.array([v], float), np.array([a], float),
                              np.array([pitch]), latest)[0])


def spec_goal(kind, step, latest):
    """METHOD.md 2.3 goal half-width G = ratio L, written from the spec: in earlier steps the next
    step's limit ("p_goal,c = p_lim,c+1, v_goal,c = v_lim,c+1", a: sigma_a = 0.416); in the
    latest step beta L with beta = 1/3 (a: beta sigma_a)."""
    lim = {"p": P_LIM, "v": V_LIM}
    beta = 1.0 / 3.0
    if step == latest:
        return beta * 0.416 if kind == "a" else beta * lim[kind][step]
    return 0.416 if kind == "a" else lim[kind][step + 1]


STEP_PAIRS = [(c, k) for k in range(5) for c in range(k + 1)]  # (step under test, latest step)


# ------------------------------------------------------------------ cell borders, every step


@pytest.mark.parametrize("step, latest", STEP_PAIRS, ids=[f"c{c}-latest{k}" for c, k in STEP_PAIRS])
def test_position_borders_of_every_step(step, latest):
    d = make()
    L, G = P_LIM[step], spec_goal("p", step, latest)
    v = V_LIM[step]  # |v| at step c's own limit keeps the state in step c (outside step c + 1)
    expected = {
        -L: 0, -L + EPS: 0, -G - EPS: 0, -G: 1, -G + EPS: 1, 0.0: 1,
        G - EPS: 1, G: 1, G + EPS: 2, L - EPS: 2, L: 2,
    }
    got = {x: disc(d, x, v, latest=latest) for x in expected}
    assert {x: s[0] for x, s in got.items()} == {x: step for x in expected}
    assert {x: s[1] for x, s in got.items()} == expected


@pytest.mark.parametrize("step, latest", STEP_PAIRS, ids=[f"c{c}-latest{k}" for c, k in STEP_PAIRS])
def test_velocity_borders_of_every_step(step, latest):
    d = make()
    L, G = V_LIM[step], spec_goal("v", step, latest)
    p = P_LIM[step]
    expected = {
        -L: 0, -L + EPS: 0, -G - EPS: 0, -G: 1, -G + EPS: 1, 0.0: 1,
        G - EPS: 1, G: 1, G + EPS: 2, L - EPS: 2, L: 2,
    }
    got = {x: disc(d, p, x, latest=latest) for x in expected}
    assert {x: s[0] for x, s in got.items()} == {x: step for x in expected}
    assert {x: s[2] for x, s in got.items()} == expected


@pytest.mark.parametrize("latest", range(5))
def test_acceleration_borders(latest):
    d = make()
    for step in range(latest + 1):
        G = spec_goal("a", step, latest)  # 0.416 or 0.138667
        expected = {-1.0: 0, -G - EPS: 0, -G: 1, 0.0: 1, G: 1, G + EPS: 2, 1.0: 2}
        got = {x: disc(d, P_LIM[step], V_LIM[step], x, latest=latest) for x in expected}
        assert {x: s[0] for x, s in got.items()} == {x: step for x in expected}
        assert {x: s[3] for x, s in got.items()} == expected, f"step {step}"


@pytest.mark.parametrize("step", range(1, 5))
def test_just_outside_a_step_falls_to_the_coarser_step(step):
    d = make()
    # p just beyond +-L_c lies in step c - 1 only, where it is a goal border (G_{c-1} = L_c) + eps -> 2 / 0
    assert disc(d, P_LIM[step] + 1e-9, 0.0, latest=4)[:2] == (step - 1, 2)
    assert disc(d, -P_LIM[step] - 1e-9, 0.0, latest=4)[:2] == (step - 1, 0)
    assert disc(d, 0.0, V_LIM[step] + 1e-9, latest=4)[0:3:2] == (step - 1, 2)
    # and exactly on +-L_c it still belongs to step c (closed interval)
    assert disc(d, P_LIM[step], 0.0, latest=4)[0] == step
    assert disc(d, 0.0, -V_LIM[step], latest=4)[0] == step


# ------------------------------------------------------------------ step selection


def test_step_is_the_minimum_over_p_v_a():
    d = make()
    # p in steps 0..3 (|p| = 0.2 <= 0.262144), v in steps 0..1 (0.7 <= 0.8 but > 0.64) -> min = 1
    assert disc(d, 0.2, 0.7)[0] == 1
    assert disc(d, 0.7, 0.2)[0] == 0  # p only in step 0 (0.7 > 0.64)
    assert disc(d, 0.0, 0.0)[0] == 4
    assert disc(d, 0.0, 0.0, latest=2)[0] == 2  # never beyond the latest step
    # a_lim = 1 in every step: acceleration never lowers the step
    assert disc(d, 0.0, 0.0, 1.0)[0] == 4
    assert disc(d, 0.0, 0.0, -1.0)[0] == 4


def test_vectorised_over_many_states():
    d = make()
    rng = np.random.default_rng(0)
    n = 500
    p, v, a = rng.uniform(-1, 1, (3, n))
    pitch = rng.integers(0, 7, n)
    out = d.discretize(p, v, a, pitch, 4)
    assert out.shape == (n, 5) and out.dtype == np.int64
    singles = np.array([disc(d, p[i], v[i], a[i], pitch[i]) for i in range(0, n, 25)])
    assert (out[::25] == singles).all()
    assert (out[:, 4] == pitch).all()
    assert out[:, 0].min() >= 0 and out[:, 0].max() <= 4
    assert set(np.unique(out[:, 1:4])) <= {0, 1, 2}


def test_latest_step_out_of_range_is_an_error():
    d = make()
    with pytest.raises(landing.ConfigError, match="latest_step"):
        disc(d, 0.0, 0.0, latest=5)


# ------------------------------------------------------------------ goals: latest vs earlier steps


def test_goal_ratio_switches_when_a_step_is_appended():
    d = make()
    # |v| = 0.9 > 0.8 keeps the state in step 0 for every latest step
    # latest = 0: G_p = 1/3, G_a = 0.1387 -> p 0.5 and a 0.2 are outside the goal
    assert disc(d, 0.5, 0.9, 0.2, latest=0)[:4] == (0, 2, 2, 2)
    # latest = 1: step 0 is an earlier step, G_p = 0.64, G_v = 0.8, G_a = 0.416 -> p, a inside
    assert disc(d, 0.5, 0.9, 0.2, latest=1)[:4] == (0, 1, 2, 1)
    # p 0.3 < 1/3 is in the goal of step 0 as the latest step
    assert disc(d, 0.3, 0.9, latest=0)[1] == 1 and disc(d, 0.34, 0.9, latest=0)[1] == 2


@pytest.mark.parametrize("latest", range(1, 5))
def test_goal_cell_of_an_earlier_step_is_unreachable(latest):
    """In a non-latest step (p_d, v_d) = (1, 1) never occurs: such an observation is in step c + 1."""
    d = make()
    rng = np.random.default_rng(latest)
    xs = [np.nextafter(lim, side) * sign for lim in P_LIM + V_LIM + [l / 3 for l in P_LIM + V_LIM]
          for side in (0.0, 2.0) for sign in (1, -1)] + [l * s for l in P_LIM + V_LIM for s in (1, -1)]
    grid = np.array(sorted(set(xs)) + list(rng.uniform(-1, 1, 400)))
    p, v = np.meshgrid(grid, grid)
    p, v = p.ravel(), v.ravel()
    out = d.discretize(p, v, np.zeros_like(p), np.full(p.shape, 3), latest)
    earlier = out[:, 0] < latest
    bad = earlier & (out[:, 1] == 1) & (out[:, 2] == 1)
    assert earlier.any()
    assert not bad.any(), (f"goal cell (1, 1) reached in an earlier step at p, v = "
                           f"{p[bad][:3].tolist()}, {v[bad][:3].tolist()} -> {out[bad][:3].tolist()}")


def test_goal_cell_of_the_latest_step_is_reachable():
    d = make()
    # final goal: |p| <= 0.16777216 / 3 = 0.0559, |v| <= 0.4096 / 3 = 0.1365
    assert disc(d, 0.05, -0.13)[:3] == (4, 1, 1)
    assert disc(d, 0.06, 0.0)[:3] == (4, 2, 1)


# ------------------------------------------------------------------ pitch index and table size


def test_pitch_index_on_the_grid():
    d = make()
    th, dth = CASE.theta_max_rad, CASE.delta_theta_rad  # 21.377 deg, 7.126 deg
    pitch = np.array([-th, -th + dth, 0.0, dth, 2 * dth, th])
    assert d.pitch_index(pitch).tolist() == [0, 1, 3, 4, 5, 6]
    # a set-point reached by three presses of +dtheta from 0, with rounding, is still index 6
    assert d.pitch_index(np.array([dth + dth + dth])).tolist() == [6]
    assert d.pitch_index(np.array([dth + 5e-6])).tolist() == [4]  # within the 1e-5 tolerance


@pytest.mark.parametrize("off", [2e-5, 1e-3, 0.5 * CASE.delta_theta_rad])
def test_pitch_off_the_grid_is_an_error(off):
    d = make()
    with pytest.raises(landing.ConfigError, match="grid"):
        d.pitch_index(np.array([0.0, off]))


def test_pitch_beyond_theta_max_is_an_error():
    d = make()
    with pytest.raises(landing.ConfigError):
        d.pitch_index(np.array([CASE.theta_max_rad + CASE.delta_theta_rad]))


def test_state_shape_and_pairs_per_step():
    d = make()
    assert d.n_steps == 5
    assert d.state_shape == (5, 3, 3, 3, 7)
    # 3 * 3 * 3 * 7 = 189 states x 3 actions = 567 pairs per step; 2835 over five
    assert int(np.prod(d.state_shape[1:])) * CASE.n_actions == 567
    assert int(np.prod(d.state_shape)) * CASE.n_actions == 2835
    hw = make(landing.get_case("hardware-rpm0.4"))
    assert hw.state_shape == (4, 3, 3, 3, 7)
