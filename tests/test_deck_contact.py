"""A tilted, heaving, rolling deck in every simulator (issue 22, item 1): contacts happen on the
tilted surface where the geometry says, at the deck's current height, at the same physics step
in the three engines, and a vehicle resting on a rolling deck is carried.

Every test drives the simulator directly, in lockstep, with the motors off (a zero wrench:
the vehicle falls under gravity alone), so nothing but the engines' contact differs.

One physics step is ``DT`` = 2 ms (the project's default ``timestep_s``). All three engines
detect contact at the start of a step, from the state the step begins with, and report it after
the step (``Simulator.contacts``); a first contact is therefore dated at the time of that
state, ``(steps - 1) * DT``. Between two such states a vehicle closing at ``v`` m/s on the deck
moves ``v * DT``: the first state in contact lies at most that far inside the deck, which is the
tolerance of the height checks (plus 0.5 mm for the engines' own contact offsets: MuJoCo's and
Bullet's solvers let a resting box sink ~0.4 mm; JSBSim's penalty springs start at zero depth).
"""

from __future__ import annotations

import math

import landing
import numpy as np
import pytest
from landing.errors import ConfigError, MissingDependencyError
from landing.registry import build_registry
from landing.rotation import quat_to_matrix
from landing.types import BodyWrench, PlatformState, VehicleState
from landing.vehicle.touchdown import touchdown_test

DT = 0.002  # one physics step (s)
G = 9.8
V = landing.HUMMINGBIRD
P = landing.PlatformGeometry()
REST_M = P.top_height_m + V.collision_bottom_m  # deck-frame height of a resting vehicle's centre
ENGINE_SLACK_M = 0.0005
TILT_AXIS = (math.cos(0.5), math.sin(0.5), 0.0)  # a horizontal axis off both deck edges
SIMULATORS = sorted(build_registry().names("simulator"))


def make_sim(name: str, n: int = 1):
    try:
        return build_registry().build("simulator", name, None, n_envs=n, vehicle=V, platform=P, timestep_s=DT,
                                      gravity_m_s2=G, seed=0)
    except MissingDependencyError as exc:
        pytest.skip(f"{name}: {exc}")


def axis_angle(axis, angle_deg: float) -> np.ndarray:
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    h = math.radians(angle_deg) / 2
    return np.array([[math.cos(h), *(math.sin(h) * a)]])


class Deck:
    """A test deck: a fixed tilt about a horizontal axis, a heave ``A sin(2 pi f t)`` and an
    optional roll oscillation ``roll_deg sin(2 pi f t)`` about x on top of the tilt."""

    def __init__(self, tilt_deg: float = 10.0, axis=TILT_AXIS, heave_m: float = 0.0,
                 roll_deg: float = 0.0, freq_hz: float = 1.0) -> None:
        self.q0 = axis_angle(axis, tilt_deg)
        self.heave_m, self.roll_rad, self.w = heave_m, math.radians(roll_deg), 2 * math.pi * freq_hz

    def state(self, t: float) -> PlatformState:
        s, c = math.sin(self.w * t), math.cos(self.w * t)
        pos = np.array([[0.0, 0.0, self.heave_m * s]])
        vel = np.array([[0.0, 0.0, self.heave_m * self.w * c]])
        acc = np.array([[0.0, 0.0, -self.heave_m * self.w ** 2 * s]])
        phi, dphi = self.roll_rad * s, self.roll_rad * self.w * c
        qr = np.array([[math.cos(phi / 2), math.sin(phi / 2), 0.0, 0.0]])
        q = _mul(qr, self.q0)  # the roll about world x, after the fixed tilt
        omega = np.array([[dphi, 0.0, 0.0]])
        return PlatformState(pos, vel, acc, q, omega)

    def plane_z(self, t: float, x: float, y: float) -> float:
        """World height of the deck's top plane at (x, y) at time t."""
        ps = self.state(t)
        R = quat_to_matrix(ps.quaternion_wxyz)[0]
        n, c = R[:, 2], ps.position_m[0] + R @ [0.0, 0.0, P.top_height_m]
        return float(c[2] - (n[0] * (x - c[0]) + n[1] * (y - c[1])) / n[2])


def _mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a[0]
    w2, x2, y2, z2 = b[0]
    return np.array([[w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                      w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2]])


MOTORS_OFF = BodyWrench(np.zeros((1, 4, 3)), np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3)))


def place_on(sim, deck: Deck, xy_deck=(0.15, 0.3), gap_m: float = 0.05, carried: bool = False) -> None:
    """Reset the vehicle aligned with the deck, its bottom ``gap_m`` above the deck top at the
    deck-frame point ``xy_deck`` (at rest, or moving with the deck with ``carried``)."""
    ps = deck.state(0.0)
    R = quat_to_matrix(ps.quaternion_wxyz)[0]
    local = np.array([xy_deck[0], xy_deck[1], REST_M + gap_m])
    pos = ps.position_m + (R @ local)[None]
    vel = np.zeros((1, 3))
    if carried:
        vel = ps.velocity_m_s + np.cross(ps.angular_velocity_rad_s, pos - ps.position_m)
    sim.reset(np.ones(1, bool), VehicleState(pos, ps.quaternion_wxyz.copy(), vel, np.zeros((1, 3))), ps)


def first_contact(sim, deck: Deck, max_steps: int = 500):
    """Step with the motors off until the engine reports contact: (time of the contact state,
    that state, the geometric test's verdict on every state before and at it)."""
    geometric = []
    for k in range(max_steps):
        state = sim.vehicle_state()
        state = VehicleState(*(np.array(a, copy=True) for a in (state.position_m, state.quaternion_wxyz,
                                                                 state.velocity_m_s, state.angular_velocity_rad_s)))
        ps = deck.state(k * DT)
        geometric.append(bool(touchdown_test(state, ps, V, P, 0.0)[0]))
        sim.step(MOTORS_OFF, ps)
        if sim.contacts()[0]:
            return k * DT, state, geometric
    raise AssertionError(f"no contact within {max_steps} steps")


def bottom_centre(state: VehicleState) -> np.ndarray:
    return state.position_m[0] - quat_to_matrix(state.quaternion_wxyz)[0] @ [0.0, 0.0, V.collision_bottom_m]


@pytest.mark.parametrize("tilt_deg", [10.0, landing.MAX_DECK_TILT_DEG])
@pytest.mark.parametrize("sim_name", SIMULATORS)
def test_a_vehicle_dropped_on_a_tilted_deck_first_touches_the_inclined_plane(sim_name: str, tilt_deg: float) -> None:
    sim = make_sim(sim_name)
    deck = Deck(tilt_deg=tilt_deg)
    place_on(sim, deck)
    t, state, _ = first_contact(sim, deck)
    b = bottom_centre(state)
    plane = deck.plane_z(t, b[0], b[1])
    v_close = -state.velocity_m_s[0] @ quat_to_matrix(deck.state(t).quaternion_wxyz)[0][:, 2]
    tol = v_close * DT + ENGINE_SLACK_M
    assert -tol <= b[2] - plane <= ENGINE_SLACK_M, (sim_name, b[2] - plane, tol)
    # the level deck's top is centimetres away there: the engine's contact is the tilted one
    assert abs(b[2] - (deck.state(t).position_m[0, 2] + P.top_height_m)) > 10 * tol
    sim.close()


@pytest.mark.parametrize("sim_name", SIMULATORS)
def test_a_heaving_decks_first_contact_is_at_its_current_height(sim_name: str) -> None:
    sim = make_sim(sim_name)
    deck = Deck(tilt_deg=10.0, heave_m=0.1, freq_hz=1.0)
    place_on(sim, deck, gap_m=0.15)
    t, state, _ = first_contact(sim, deck)
    b = bottom_centre(state)
    ps = deck.state(t)
    n = quat_to_matrix(ps.quaternion_wxyz)[0][:, 2]
    v_close = (ps.velocity_m_s[0] - state.velocity_m_s[0]) @ n
    tol = v_close * DT + ENGINE_SLACK_M
    assert -tol <= b[2] - deck.plane_z(t, b[0], b[1]) <= ENGINE_SLACK_M, (sim_name, b[2] - deck.plane_z(t, b[0], b[1]))
    # where the deck was at the start is far from where it is met
    assert abs(b[2] - deck.plane_z(0.0, b[0], b[1])) > 10 * tol
    sim.close()


@pytest.mark.parametrize("deck", [Deck(tilt_deg=10.0), Deck(tilt_deg=10.0, heave_m=0.1, freq_hz=1.0)],
                         ids=["tilted", "heaving"])
def test_the_simulators_agree_on_first_contact_time_within_one_physics_step(deck: Deck) -> None:
    times = {}
    for name in SIMULATORS:
        try:
            sim = build_registry().build("simulator", name, None, n_envs=1, vehicle=V, platform=P, timestep_s=DT,
                                         gravity_m_s2=G, seed=0)
        except MissingDependencyError:
            continue
        place_on(sim, deck, gap_m=0.15 if deck.heave_m else 0.05)
        times[name] = first_contact(sim, deck)[0]
        sim.close()
    if len(times) < 2:
        pytest.skip(f"fewer than two simulators installed ({sorted(times)})")
    assert max(times.values()) - min(times.values()) <= DT + 1e-12, times


@pytest.mark.parametrize("sim_name", SIMULATORS)
def test_the_geometric_touchdown_agrees_with_the_engines_contact_on_a_tilted_deck(sim_name: str) -> None:
    sim = make_sim(sim_name)
    deck = Deck(tilt_deg=10.0)
    place_on(sim, deck, xy_deck=(0.1, 0.35))
    t, state, geometric = first_contact(sim, deck)
    k = round(t / DT)
    first_geometric = geometric.index(True) if True in geometric else None
    assert first_geometric is not None and abs(first_geometric - k) <= 1, (sim_name, first_geometric, k)
    # the world-frame (level) test on the same state disagrees: it would not have fired
    level = PlatformState(deck.state(t).position_m, np.zeros((1, 3)), np.zeros((1, 3)))
    assert not touchdown_test(state, level, V, P, 0.0)[0]
    sim.close()


@pytest.mark.parametrize("sim_name", SIMULATORS)
def test_a_vehicle_resting_on_a_rolling_heaving_deck_is_carried(sim_name: str) -> None:
    sim = make_sim(sim_name)
    deck = Deck(tilt_deg=5.0, heave_m=0.05, roll_deg=8.0, freq_hz=0.5)
    xy = (0.1, 0.2)
    place_on(sim, deck, xy_deck=xy, gap_m=0.0, carried=True)
    slip = sink = 0.0
    for k in range(int(2.0 / DT)):
        sim.step(MOTORS_OFF, deck.state(k * DT))
        ps = deck.state((k + 1) * DT)
        R = quat_to_matrix(ps.quaternion_wxyz)[0]
        local = R.T @ (sim.vehicle_state().position_m[0] - ps.position_m[0])
        slip = max(slip, math.hypot(local[0] - xy[0], local[1] - xy[1]))
        sink = max(sink, abs(local[2] - REST_M))
    # on the deck all along (not flung off, not sunk in) and where it was put, to the engines'
    # creep: JSBSim's regularised friction creeps (about 11 mm here), MuJoCo's soft contact ~5 mm,
    # Bullet < 1 mm; a deck whose rotation did not reach the contact (no omega x r in the
    # surface velocity) lets the vehicle slip ~5 cm over this roll
    assert sink < 0.005, (sim_name, sink)
    assert slip < 0.02, (sim_name, slip)
    sim.close()


@pytest.mark.parametrize("sim_name", SIMULATORS)
def test_a_tilt_beyond_the_tested_limit_is_refused_in_one_line(sim_name: str) -> None:
    sim = make_sim(sim_name)
    deck = Deck(tilt_deg=landing.MAX_DECK_TILT_DEG + 1.0)
    with pytest.raises(ConfigError, match="MAX_DECK_TILT_DEG = 30") as err:
        place_on(sim, deck)
        sim.step(MOTORS_OFF, deck.state(0.0))
    assert "\n" not in str(err.value)
    sim.close()


class TiltedDeckMotion:
    """A static deck tilted ``tilt_deg`` about world x (a roll), as a vectorised motion for the
    loop: ``state(t)`` for times of any shape (..., N)."""

    def __init__(self, tilt_deg: float) -> None:
        h = math.radians(tilt_deg) / 2
        self.q = np.array([math.cos(h), math.sin(h), 0.0, 0.0])

    def state(self, t_s: np.ndarray) -> PlatformState:
        t = np.asarray(t_s, float)
        z = np.zeros(t.shape + (3,))
        return PlatformState(z, z.copy(), z.copy(), np.broadcast_to(self.q, t.shape + (4,)).copy(), z.copy())


@pytest.mark.parametrize("sim_name", SIMULATORS)
def test_the_loop_judges_a_touchdown_on_a_tilted_deck_in_the_decks_frame(sim_name: str) -> None:
    from landing.types import Setpoints
    from landing.vehicle.contact import LandDetectorConfig
    from landing.vehicle.simulated import SimulatedVehicle

    sim = make_sim(sim_name)
    tilt = 10.0
    veh = SimulatedVehicle(sim, TiltedDeckMotion(tilt), vehicle=V, platform=P, agent_rate_hz=20.0)
    y = 0.3  # uphill: the tilted top is y tan(10 deg) = 5 cm above the level one here
    plane = P.top_height_m / math.cos(math.radians(tilt)) + y * math.tan(math.radians(tilt))
    veh.reset(np.ones(1, bool), np.array([[0.0, y, plane + V.collision_bottom_m + 0.15]]))
    veh.watch(np.ones(1, bool), LandDetectorConfig())
    sp = Setpoints.hold(1)
    sp.thrust_n = np.zeros(1)  # motors off: it falls
    for _ in range(40):
        veh.advance(sp)
        if veh.touchdown.happened[0]:
            break
    td, rec = veh.touchdown, veh.contact
    assert td.happened[0] and rec.touched[0]
    # the vehicle is level, the deck tilted: 10 degrees relative to the deck (0 on a level one)
    assert rec.tilt_rad[0] == pytest.approx(math.radians(tilt), abs=math.radians(1.0))
    # it falls straight down at ~1.7 m/s: into the deck along its normal cos(10 deg) of that,
    # along the deck sin(10 deg) of it
    speed = math.sqrt(2 * G * 0.15)
    assert rec.v_down_m_s[0] == pytest.approx(speed * math.cos(math.radians(tilt)), rel=0.1)
    assert rec.v_horizontal_m_s[0] == pytest.approx(speed * math.sin(math.radians(tilt)), rel=0.2)
    assert td.relative_velocity_m_s[0, 2] == pytest.approx(speed * math.cos(math.radians(tilt)), rel=0.1)
    # latched where the tilted top is: the lowest box corner within one sensing tick's fall of it
    # the success test's offset is the one in the deck's plane (the world's x, y differ by centimetres)
    from landing.deck import deck_matrix, to_deck_frame

    in_plane = to_deck_frame(deck_matrix(TiltedDeckMotion(tilt).q[None]), td.platform_position_m[:1],
                             td.vehicle_position_m[:1])[0, :2]
    assert td.on_tilted_deck[0]
    np.testing.assert_allclose(td.offset_xy_m()[0], in_plane, atol=1e-12)
    assert abs(in_plane[1] - td.vehicle_position_m[0, 1]) > 0.05
    low = td.vehicle_position_m[0, 2] - V.collision_bottom_m - (V.collision_box_m[1] / 2) * math.sin(math.radians(tilt))
    assert abs(low - plane) < speed * 0.01 + 0.005 + V.collision_bottom_m * (1 - math.cos(math.radians(tilt)))
    sim.close()
