"""A tilted, rolling, heaving deck through the simulated vehicle's loops (issue 22): the fused
loop (physics compiled, MuJoCo's decks posed in the kernel) gives the generic loop's numbers
exactly, and a deck beyond the tested tilt stops the loop with a one-line error."""

from __future__ import annotations

import math

import landing
import numpy as np
import pytest
from landing.errors import ConfigError
from landing.registry import build_registry
from landing.types import PlatformGeometry, PlatformState, Setpoints
from landing.vehicle.contact import LandDetectorConfig
from landing.vehicle.simulated import SimulatedVehicle
from landing.testing import WithoutCompiledStep

pytest.importorskip("mujoco", reason="the mujoco package is not installed")


class RollingDeck:
    """Vectorised test motion: a fixed tilt about x plus a roll oscillation about x and a heave,
    for times of any shape (..., N)."""

    def __init__(self, tilt_deg: float = 5.0, roll_deg: float = 6.0, heave_m: float = 0.1, freq_hz: float = 0.5):
        self.tilt, self.roll = math.radians(tilt_deg), math.radians(roll_deg)
        self.heave, self.w = heave_m, 2 * math.pi * freq_hz

    def state(self, t_s: np.ndarray) -> PlatformState:
        t = np.asarray(t_s, dtype=float)
        s, c = np.sin(self.w * t), np.cos(self.w * t)
        z = np.zeros(t.shape + (3,))
        pos, vel, acc = z.copy(), z.copy(), z.copy()
        pos[..., 2], vel[..., 2], acc[..., 2] = self.heave * s, self.heave * self.w * c, -self.heave * self.w ** 2 * s
        phi = self.tilt + self.roll * s
        q = np.zeros(t.shape + (4,))
        q[..., 0], q[..., 1] = np.cos(phi / 2), np.sin(phi / 2)
        omega = z.copy()
        omega[..., 0] = self.roll * self.w * c
        return PlatformState(pos, vel, acc, q, omega)


_Generic = WithoutCompiledStep


def _fly(generic: bool, motion=None) -> dict[str, np.ndarray]:
    geometry = PlatformGeometry()
    sim = build_registry().build("simulator", "mujoco", None, n_envs=2, vehicle=landing.HUMMINGBIRD,
                                 platform=geometry, timestep_s=0.002, gravity_m_s2=9.8, seed=0)
    if generic:
        sim = _Generic(sim)
    veh = SimulatedVehicle(sim, motion or RollingDeck(), vehicle=landing.HUMMINGBIRD, platform=geometry,
                           agent_rate_hz=20.0, seed=2)
    assert (veh._fused is None) == generic
    sp = Setpoints.hold(2, -0.6)
    veh.reset(np.ones(2, bool), np.array([[0.1, 0.2, 0.8], [-0.2, -0.1, 1.0]]), 0.0, sp)
    veh.watch(np.ones(2, bool), LandDetectorConfig())
    out: dict[str, list] = {}
    for k in range(50):
        sp.pitch_rad[:] = 0.05 * np.sin(0.4 * k)
        veh.advance(sp)
        st, ob, rec, td = veh.vehicle_state(), veh.observation, veh.contact, veh.touchdown
        for key, value in (("position", st.position_m), ("quaternion", st.quaternion_wxyz),
                           ("observed_position", ob.position_m), ("deck_v_normal", ob.deck_velocity_normal_m_s),
                           ("deck_roll", ob.deck_roll_rad), ("cmd", veh.fc.cmd), ("touchdown", td.happened),
                           ("touchdown_time", td.time_s), ("first_contact", rec.first_time_s),
                           ("v_down", rec.v_down_m_s), ("tilt", rec.tilt_rad), ("peak_force", rec.peak_step_force_n)):
            out.setdefault(key, []).append(np.array(value, dtype=float, copy=True))
    sim.close()
    return {key: np.array(v) for key, v in out.items()}


def test_the_fused_loop_gives_the_generic_loops_numbers_on_a_rolling_heaving_deck(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)  # MuJoCo's warnings file
    fused, generic = _fly(False), _fly(True)
    for key in fused:
        np.testing.assert_array_equal(fused[key], generic[key], err_msg=key)
    # both vehicles came down on the deck, by the geometric test and in the engine, and pressed on it
    assert fused["touchdown"][-1].all() and np.isfinite(fused["first_contact"][-1]).all()
    assert (fused["peak_force"][-1] > 0).all()
    assert np.ptp(fused["deck_roll"][:, 0]) > 0.1  # the deck rolled under them meanwhile


def test_a_deck_beyond_the_tested_tilt_stops_the_loop_in_one_line() -> None:
    with pytest.raises(ConfigError, match="MAX_DECK_TILT_DEG") as err:
        _fly(False, RollingDeck(tilt_deg=landing.MAX_DECK_TILT_DEG - 2.0, roll_deg=5.0))
    assert "\n" not in str(err.value)


def test_the_fly_zones_floor_follows_a_deck_below_the_level_top() -> None:
    from landing.case import get_case
    from landing.deck import floor_drop_m
    from landing.learning.reward import End, basis_end

    top, half = 0.305, 0.5
    z = np.zeros((2, 3))
    assert floor_drop_m(PlatformState(z, z, z), top, half) is None  # level on the ground: as before
    heave = z.copy()
    heave[:, 2] = [-0.2, 0.1]
    assert floor_drop_m(PlatformState(heave, z, z), top, half) == pytest.approx([0.2, 0.0])
    tilted = RollingDeck(tilt_deg=10.0, roll_deg=0.0, heave_m=0.0).state(np.zeros(2))
    low_edge = top * math.cos(math.radians(10)) - half * math.sin(math.radians(10))
    drop = floor_drop_m(tilted, top, half)
    assert drop == pytest.approx([top - low_edge] * 2)
    # a vehicle sitting on the tilted deck's low edge is under the training's minimum altitude
    # (0.3 m) yet not too low: it is on the deck
    case = get_case("simulation-rpm1.6")
    pos = np.array([[0.0, -0.45, low_edge + 0.06]] * 2)
    args = (case, np.zeros(2, dtype=np.int64), pos, np.zeros(2, bool), np.ones(2, bool), np.zeros(2, bool))
    assert (basis_end(*args) == End.MIN_ALTITUDE).all()
    assert (basis_end(*args, drop) == End.TOUCHDOWN).all()


def test_a_checkpoint_of_a_vehicle_on_a_tilted_deck_restores_into_a_fresh_build(tmp_path, monkeypatch) -> None:
    from landing import snapshot

    monkeypatch.chdir(tmp_path)

    def build():
        geometry = PlatformGeometry()
        sim = build_registry().build("simulator", "mujoco", None, n_envs=1, vehicle=landing.HUMMINGBIRD,
                                     platform=geometry, timestep_s=0.002, gravity_m_s2=9.8, seed=0)
        veh = SimulatedVehicle(sim, RollingDeck(), vehicle=landing.HUMMINGBIRD, platform=geometry, agent_rate_hz=20.0)
        veh.reset(np.ones(1, bool), np.array([[0.0, 0.0, 0.8]]), 0.0, Setpoints.hold(1, -0.5))
        return veh

    a = build()
    for _ in range(10):
        a.advance()
    arrays, rest = snapshot.capture(a)
    b = build()
    snapshot.restore(b, arrays, rest)
    for _ in range(10):
        a.advance()
        b.advance()
    np.testing.assert_array_equal(a.vehicle_state().position_m, b.vehicle_state().position_m)
    np.testing.assert_array_equal(a.observation.deck_roll_rad, b.observation.deck_roll_rad)


def test_the_decks_heave_at_the_first_contact_is_measured_beside_its_mean() -> None:
    """The quiescent-period figure: on a heaving deck the deck's own vertical speed at the first
    contact and its mean over the trial until then (both > 0, within the motion's largest heave
    speed); on a level deck both 0, and the table says "-"."""
    from landing import run as runlib
    from landing.cli.touchdown import cell_text
    from landing.config import load_run_config
    from landing.registry import build_registry

    reg = build_registry()
    cfg = load_run_config(reg, {}, {"controller": "pi"}, {"eval": {"trials": 6, "batch": 6, "noise": "none"}})
    name, ctrl_cfg = cfg.component("controller")
    res = runlib.evaluate_controller(reg, cfg, name, ctrl_cfg, ["stewart", "static"], cfg.eval, 7)
    heave, level = (res["metrics"][s]["noiseless"] for s in ("stewart", "static"))
    from landing.plugins.motion_deck import StewartConfig

    sines = StewartConfig()  # the heave's largest speed: every sine's amplitude times its rate at once
    fastest = sum(a * 2 * np.pi / p for a, p in zip(sines.heave_amplitudes_m, sines.heave_periods_s))
    for key in ("deck_heave_m_s", "deck_heave_mean_m_s"):
        assert 0.0 < heave[key]["median"] <= heave[key]["p95"] <= fastest + 1e-9, (key, heave[key], fastest)
        assert level[key]["median"] == 0.0 and level[key]["p95"] == 0.0
    assert cell_text(level)[-1] == "-" and "/" in cell_text(heave)[-1]
