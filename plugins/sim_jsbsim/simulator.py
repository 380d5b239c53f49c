"""N independent JSBSim instances driven from Python, one physics step at a time.

Each environment owns one ``FGFDMExec`` loaded with the generated quadrotor model
(:mod:`.model`). A step writes the wrench into the external-force properties (body FRD,
lbf and lbf ft, through cached property nodes: a node write is ~10x cheaper than a
lookup by name) and runs the executive once. The platform is a kinematic object known only
to the core. JSBSim's ground reactions touch earth-fixed terrain only, so the moving platform
pushes on the vehicle through the plugin's own contact model (:mod:`.contact`), whose force is
added to the rotor forces; :meth:`contacts` and :meth:`contact_forces` report it.
"""

from __future__ import annotations

import difflib
import math
import shutil
import tempfile
import weakref
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

import numba
import numpy as np

from landing import BodyWrench, PlatformGeometry, PlatformState, PluginError, VehicleParams, VehicleState, check_deck_tilt
from landing.frames import enu_to_ned, flu_to_frd

from . import model
from .contact import SLIP_SPEED_M_S, contact_constants, platform_contact, tilted_platform_contact
from .frames import (
    FT_M,
    LBF_FT_N_M,
    LBF_N,
    LocalTangentPlane,
    ned_euler_from_quat_enu_flu,
    slug_ft2_to_kg_m2,
    slug_to_kg,
)

__all__ = ["JsbsimSimulator", "EnvironmentSettings", "check_properties", "EARTH_RADIUS_M"]

EARTH_RADIUS_M = 6371008.8  # IUGG mean Earth radius: the generated planet is this sphere

# The order of these tuples is the order of the raw value rows below.
STATE_PROPS = ("position/ecef-x-ft", "position/ecef-y-ft", "position/ecef-z-ft",
               "attitude/phi-rad", "attitude/theta-rad", "attitude/psi-rad",
               "velocities/v-north-fps", "velocities/v-east-fps", "velocities/v-down-fps",
               "velocities/p-rad_sec", "velocities/q-rad_sec", "velocities/r-rad_sec")
# FGInitialCondition derives some values from others as they are set: in this order (attitude
# before the NED velocity, which it stores in body axes) a state round-trips (tested).
IC_PROPS = ("ic/lat-gc-rad", "ic/long-gc-rad", "ic/h-sl-ft",
            "ic/phi-rad", "ic/theta-rad", "ic/psi-true-rad",
            "ic/vn-fps", "ic/ve-fps", "ic/vd-fps",
            "ic/p-rad_sec", "ic/q-rad_sec", "ic/r-rad_sec")
STEP_PROPS = tuple(p for rotor in model.ROTOR_FORCE_PROPS for p in rotor) + model.TORQUE_PROPS
WIND_PROPS = ("atmosphere/wind-north-fps", "atmosphere/wind-east-fps", "atmosphere/wind-down-fps")
TURBULENCE_TYPE_PROP = "atmosphere/turb-type"
TURBULENCE_SEVERITY_PROP = "atmosphere/turbulence/milspec/severity"
TURBULENCE_W20_PROP = "atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"
TURBULENCE_SEED_PROP = "atmosphere/randomseed"
TERRAIN_PROP = "ic/terrain-elevation-ft"
# ned_to_enu and ft -> m fused into one index and one multiply on the raw state rows.
# Switches of the models that must not run a zero-length step (see _reevaluate).
GEAR_ENABLED_PROP = "simulation/models/FGGroundReactions/enabled"
WINDS_ENABLED_PROP = "simulation/models/FGWinds/enabled"
# Rates by rectangular Euler: a wrench held constant over the step (the Simulator contract)
# then changes the velocity by exactly dt * a, with no multistep history to be spoilt by
# the step changes of the commanded thrust. Positions by Adams-Bashforth 2, i.e. with the
# mid-step velocity, because JSBSim integrates positions before rates: rectangular Euler
# there lags by dt/2 (1 cm after 1 s of free fall), AB2 is exact for constant acceleration.
INTEGRATORS = {"simulation/integrator/rate/rotational": 1.0,
               "simulation/integrator/rate/translational": 1.0,
               "simulation/integrator/position/rotational": 3.0,
               "simulation/integrator/position/translational": 3.0,
               "simulation/gravity-model": 0.0}  # spherical GM / r^2: the planet has no J2
WRITTEN_PROPS = (STEP_PROPS + IC_PROPS + WIND_PROPS + tuple(INTEGRATORS) + model.ROTOR_MAGNITUDE_PROPS
                 + (model.TORQUE_MAGNITUDE_PROP, model.DRAG_COEFFICIENT_PROP, TURBULENCE_TYPE_PROP,
                    TURBULENCE_SEVERITY_PROP, TURBULENCE_W20_PROP, TURBULENCE_SEED_PROP, TERRAIN_PROP,
                    GEAR_ENABLED_PROP, WINDS_ENABLED_PROP))
READ_PROPS = STATE_PROPS + ("accelerations/gravity-ft_sec2", "inertia/mass-slugs",
                            "inertia/ixx-slugs_ft2", "inertia/iyy-slugs_ft2", "inertia/izz-slugs_ft2",
                            "inertial/sea-level-radius_ft")


def check_properties(catalog: Iterable[str], names: Iterable[str], access: str) -> None:
    """Raise PluginError unless every name is in the JSBSim property catalog with ``access``.

    Args:
        catalog: entries as ``FGFDMExec.get_property_catalog()`` gives them, ``"name (RW)"``.
        names: property names the simulator will use.
        access: ``"R"`` for names it reads, ``"W"`` for names it writes.
    """
    modes = {}
    for entry in catalog:
        name, _, mode = entry.rpartition(" (")
        modes[name or entry] = mode.rstrip(")")
    problems = []
    for name in names:
        if name not in modes:
            near = difflib.get_close_matches(name, list(modes), n=1)
            hint = f" (did you mean '{near[0]}'?)" if near else ""
            problems.append(f"'{name}' does not exist{hint}")
        elif access not in modes[name]:
            problems.append(f"'{name}' is not {'writable' if access == 'W' else 'readable'}")
    if problems:
        raise PluginError("the JSBSim model does not match the sim_jsbsim plugin: property "
                          + "; ".join(problems) + ". A new JSBSim release may have renamed it; "
                          "pin jsbsim to a tested version (1.3.x) or report the plugin bug")


@dataclass(frozen=True)
class EnvironmentSettings:
    """Wind, turbulence and drag in JSBSim units, as prepared from the plugin's config.

    Attributes:
        wind_ned_fps: mean wind (north, east, down), ft/s.
        turbulence_type: JSBSim ``atmosphere/turb-type`` code (0 none, 3 milspec, 4 tustin).
        turbulence_severity: MIL-F-8785C probability-of-exceedance index.
        turbulence_w20_fps: wind speed at 20 ft, sets the low-altitude turbulence intensity.
        drag_lbs_per_fps: linear drag coefficient on the air-relative velocity.
    """

    wind_ned_fps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    turbulence_type: int = 0
    turbulence_severity: int = 0
    turbulence_w20_fps: float = 0.0
    drag_lbs_per_fps: float = 0.0


class JsbsimSimulator:
    """The ``landing.Simulator`` backed by N JSBSim executives (see the module docstring)."""

    def __init__(self, jsbsim: Any, *, n_envs: int, vehicle: VehicleParams, timestep_s: float,
                 gravity_m_s2: float, seed: int, origin_lat_rad: float, origin_lon_rad: float,
                 origin_alt_m: float, environment: EnvironmentSettings, platform: PlatformGeometry | None = None,
                 platform_friction: float = 1.0) -> None:
        self.n_envs = n_envs
        self.timestep_s = timestep_s
        # The backend can always model wind (it is a config switch, see JsbsimConfig.wind);
        # contact with the platform needs its geometry (the factory's ``platform``).
        self.features = frozenset({"wind", "contact", "contact_force"} if platform is not None else {"wind"})
        self._platform = platform
        self._friction = float(platform_friction)
        self._k, self._c = contact_constants(vehicle.mass_kg, model.CONTACT_STIFFNESS_HZ, model.CONTACT_DAMPING_RATIO)
        self._box_half = np.asarray(vehicle.collision_box_m, dtype=float) / 2
        self._mean_rotor = np.asarray(vehicle.rotor_positions_body_m, dtype=float).mean(axis=0)
        self._c_force, self._c_torque = np.zeros((n_envs, 3)), np.zeros((n_envs, 3))
        self._c_normal, self._c_touch = np.zeros(n_envs), np.zeros(n_envs, dtype=bool)
        self._cached: VehicleState | None = None
        self._vehicle = vehicle
        self._env = environment
        self._ltp = LocalTangentPlane(origin_lat_rad, origin_lon_rad, origin_alt_m, EARTH_RADIUS_M)
        self._rng = np.random.default_rng(seed)
        self._root = Path(tempfile.mkdtemp(prefix="landing-jsbsim-"))
        # Removes the model files even if close() is never called.
        self._cleanup = weakref.finalize(self, shutil.rmtree, self._root, True)
        planet = model.write_model(self._root, vehicle, gravity_m_s2, EARTH_RADIUS_M, origin_alt_m)
        self._fdms = []
        jsbsim.FGJSBBase().debug_lvl = 0  # the static level: no start-up banner on stdout (breaks --json)
        for _ in range(n_envs):
            fdm = jsbsim.FGFDMExec(str(self._root), None)
            fdm.set_debug_level(0)
            # The planet must be loaded before the aircraft, which initialises from it.
            if not (fdm.load_planet(str(planet), False) and fdm.load_model(model.MODEL_NAME)):
                raise PluginError(f"JSBSim could not load the generated model in {self._root}")
            self._fdms.append(fdm)
        catalog = self._fdms[0].get_property_catalog()
        check_properties(catalog, WRITTEN_PROPS, "W")
        check_properties(catalog, READ_PROPS, "R")
        self._step_setters, self._ic_setters, self._getters = [], [], []
        self._gear_on, self._winds_on = [], []
        self._wrench_buf = np.zeros((n_envs, 3 * model.N_ROTORS + 3))
        for fdm in self._fdms:
            pm = fdm.get_property_manager()
            self._step_setters.append([pm.get_node(p, False).set_double_value for p in STEP_PROPS])
            self._ic_setters.append([pm.get_node(p, False).set_double_value for p in IC_PROPS])
            self._getters.append([pm.get_node(p, False).get_double_value for p in STATE_PROPS])
            self._gear_on.append(pm.get_node(GEAR_ENABLED_PROP, False).set_double_value)
            self._winds_on.append(pm.get_node(WINDS_ENABLED_PROP, False).set_double_value)
            fdm.set_dt(timestep_s)
            for name, value in INTEGRATORS.items():
                fdm[name] = value
            for name in model.ROTOR_MAGNITUDE_PROPS + (model.TORQUE_MAGNITUDE_PROP,):
                fdm[name] = 1.0  # the force components go into the direction vectors
            fdm[TERRAIN_PROP] = origin_alt_m / FT_M  # the ground is ENU z = 0
        start = VehicleState.at_rest(np.tile([0.0, 0.0, vehicle.collision_bottom_m], (n_envs, 1)))
        self.reset(np.ones(n_envs, dtype=bool), start, None)
        self._check_model(gravity_m_s2)

    # ------------------------------------------------------------------ Simulator protocol

    def reset(self, mask: np.ndarray, vehicle: VehicleState, platform: PlatformState | None) -> None:
        """Re-initialise the masked environments at the rows of ``vehicle`` (platform: kinematic)."""
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != (self.n_envs,):
            raise ValueError(f"mask must have shape ({self.n_envs},), got {mask.shape}")
        idx = np.flatnonzero(mask)
        if idx.size == 0:
            return
        self._cached = None
        self._c_normal[idx] = 0.0
        self._c_touch[idx] = False
        lat, lon, alt = self._ltp.from_enu(np.asarray(vehicle.position_m, dtype=float)[idx])
        phi, theta, psi = ned_euler_from_quat_enu_flu(np.asarray(vehicle.quaternion_wxyz, dtype=float)[idx])
        v_ned_fps = enu_to_ned(np.asarray(vehicle.velocity_m_s, dtype=float)[idx]) / FT_M
        pqr = flu_to_frd(np.asarray(vehicle.angular_velocity_rad_s, dtype=float)[idx])
        rows = np.column_stack([lat, lon, alt / FT_M, phi, theta, psi, v_ned_fps, pqr]).tolist()
        for i, row in zip(idx.tolist(), rows):
            for set_value, value in zip(self._ic_setters[i], row):
                set_value(value)
            fdm = self._fdms[i]
            for set_value in self._step_setters[i]:
                set_value(0.0)  # no stale wrench from the previous episode
            # Winds stay out of run_ic, a zero-length step: Tustin turbulence would turn NaN.
            self._winds_on[i](0.0)
            ok = fdm.run_ic()
            self._winds_on[i](1.0)
            if not ok:
                raise PluginError(f"JSBSim rejected the initial condition of environment {i}")
            # After run_ic, which replaces the atmosphere's wind by the IC's (zero) one; then
            # the first step's derivatives are evaluated in the mean wind (no turbulence yet).
            self._apply_environment(fdm)
            fdm[TURBULENCE_TYPE_PROP] = 0.0
            self._reevaluate(i, winds=True)
            fdm[TURBULENCE_TYPE_PROP] = float(self._env.turbulence_type)

    def step(self, wrench: BodyWrench, platform: PlatformState | None = None) -> None:
        """Advance every environment by one timestep under ``wrench`` (held over the step)."""
        forces = np.asarray(wrench.rotor_forces_body_n, dtype=float)
        torques = np.asarray(wrench.rotor_torques_body_nm, dtype=float)
        if forces.shape != (self.n_envs, model.N_ROTORS, 3) or torques.shape != (self.n_envs, 3):
            raise ValueError(f"wrench must have rotor forces ({self.n_envs}, {model.N_ROTORS}, 3) and "
                             f"torques ({self.n_envs}, 3), got {forces.shape} and {torques.shape}")
        if self._platform is not None and platform is not None:
            forces, torques = self._with_contact(forces, torques, platform)
        self._cached = None
        _wrench_kernel(forces, torques, self._wrench_buf)
        values = self._wrench_buf.tolist()
        for i, (fdm, setters, row) in enumerate(zip(self._fdms, self._step_setters, values)):
            for set_value, value in zip(setters, row):
                set_value(value)
            # JSBSim integrates first and evaluates forces after, so a plain run() would
            # apply this wrench one step late: evaluate the derivatives under it first.
            self._reevaluate(i, winds=False)
            if not fdm.run():
                raise PluginError(f"JSBSim stopped environment {i} (FGFDMExec.run returned false)")

    def vehicle_state(self) -> VehicleState:
        """Vehicle states in env-local ENU about the configured origin, body FLU rates.

        Fresh arrays on every call (the caller may modify them), read from JSBSim's ECEF
        position, Euler angles, local NED velocity and body rates.
        """
        if self._cached is None:
            raw = np.array([[get() for get in getters] for getters in self._getters])
            n = raw.shape[0]
            position, quat, velocity, omega = np.empty((n, 3)), np.empty((n, 4)), np.empty((n, 3)), np.empty((n, 3))
            # one compiled pass instead of ~15 small numpy operations per physics step
            _state_kernel(raw, self._ltp._origin, self._ltp._basis, position, quat, velocity, omega)
            self._cached = VehicleState(position, quat, velocity, omega)
        st = self._cached  # read once per step (the contact model needs it too); fresh copies out
        return VehicleState(st.position_m.copy(), st.quaternion_wxyz.copy(), st.velocity_m_s.copy(),
                            st.angular_velocity_rad_s.copy())

    def _with_contact(self, forces: np.ndarray, torques: np.ndarray,
                      platform: PlatformState) -> tuple[np.ndarray, np.ndarray]:
        """The rotor forces and pure torques with the platform's contact wrench added: its force
        shared by the rotor hubs, its moment (less the one those shares make) as pure torque."""
        if self._cached is None:
            self.vehicle_state()
        st, geo = self._cached, self._platform
        if platform.level:
            platform_contact(st.position_m, st.quaternion_wxyz, st.velocity_m_s, st.angular_velocity_rad_s,
                             np.asarray(platform.position_m, dtype=float), np.asarray(platform.velocity_m_s, dtype=float),
                             geo.size_xy_m / 2, geo.top_height_m, self._box_half, self._k, self._c, self._friction,
                             SLIP_SPEED_M_S, self._c_force, self._c_torque, self._c_normal, self._c_touch)
        else:
            check_deck_tilt(platform, where="sim_jsbsim")
            f = np.ascontiguousarray
            q = platform.attitude_wxyz()
            q = q / np.linalg.norm(q, axis=1, keepdims=True)
            tilted_platform_contact(st.position_m, st.quaternion_wxyz, st.velocity_m_s, st.angular_velocity_rad_s,
                                    f(platform.position_m, dtype=float), f(platform.velocity_m_s, dtype=float),
                                    f(q, dtype=float), f(platform.angular_velocity(), dtype=float),
                                    geo.size_xy_m / 2, geo.top_height_m, self._box_half, self._k, self._c,
                                    self._friction, SLIP_SPEED_M_S, self._c_force, self._c_torque, self._c_normal,
                                    self._c_touch)
        if not self._c_touch.any():
            return forces, torques
        nr = forces.shape[1]
        forces = forces + self._c_force[:, None, :] / nr
        torques = torques + self._c_torque - np.cross(self._mean_rotor, self._c_force)
        return forces, torques

    def engine_step(self) -> Any:
        """A zero-argument callable running each executive once (``FGFDMExec.run``), the
        engine's own step (``landing bench``'s baseline); the last wrench is held."""
        fdms = list(self._fdms)

        def run_all() -> None:
            for fdm in fdms:
                fdm.run()

        return run_all

    def contacts(self) -> np.ndarray:
        """(N,) bool: a corner of the collision box pressed on the platform during the last step
        (the plugin's contact model; all False without the platform's geometry)."""
        return self._c_touch.copy()

    def contact_forces(self) -> np.ndarray:
        """(N,) total normal force (N) of the platform on the vehicle during the last step."""
        return self._c_normal.copy()

    def close(self) -> None:
        """Drop the executives and delete the generated model files. Safe to call twice."""
        self._fdms, self._step_setters, self._ic_setters, self._getters = [], [], [], []
        self._gear_on, self._winds_on = [], []
        self._cleanup()

    # ------------------------------------------------------------------ internals

    @property
    def model_dir(self) -> Path:
        """Root directory of the generated model files (removed by :meth:`close`)."""
        return self._root

    def _reevaluate(self, i: int, *, winds: bool) -> None:
        """Recompute forces and state derivatives of env ``i`` at its current state, dt = 0.

        Ground reactions (and winds unless ``winds``) are left out: their forces, computed at
        the end of the last step at this same state, stay valid, while a zero-length step
        corrupts their filter states (the feet gain energy; Tustin turbulence divides by
        tan(dt) and turns NaN).
        """
        fdm = self._fdms[i]
        fdm.suspend_integration()
        self._gear_on[i](0.0)
        if not winds:
            self._winds_on[i](0.0)
        fdm.run()
        self._gear_on[i](1.0)
        self._winds_on[i](1.0)
        fdm.resume_integration()

    def _apply_environment(self, fdm: Any) -> None:
        env = self._env
        for name, value in zip(WIND_PROPS, env.wind_ned_fps):
            fdm[name] = value
        fdm[model.DRAG_COEFFICIENT_PROP] = env.drag_lbs_per_fps
        fdm[TURBULENCE_TYPE_PROP] = float(env.turbulence_type)
        if env.turbulence_type:
            fdm[TURBULENCE_SEVERITY_PROP] = float(env.turbulence_severity)
            fdm[TURBULENCE_W20_PROP] = env.turbulence_w20_fps
            # A fresh, seed-derived stream per episode: reproducible, yet not the same gusts
            # in every episode.
            fdm[TURBULENCE_SEED_PROP] = float(self._rng.integers(1, 2**31 - 1))

    def _check_model(self, gravity_m_s2: float) -> None:
        # JSBSim converts every unit itself; check that what it built is the vehicle we meant.
        fdm, v = self._fdms[0], self._vehicle
        got = {"mass (kg)": float(slug_to_kg(fdm["inertia/mass-slugs"])),
               "Ixx (kg m^2)": float(slug_ft2_to_kg_m2(fdm["inertia/ixx-slugs_ft2"])),
               "Iyy (kg m^2)": float(slug_ft2_to_kg_m2(fdm["inertia/iyy-slugs_ft2"])),
               "Izz (kg m^2)": float(slug_ft2_to_kg_m2(fdm["inertia/izz-slugs_ft2"])),
               # at the start height, a few cm above the origin: 1e-8 relative
               "gravity (m/s^2)": fdm["accelerations/gravity-ft_sec2"] * FT_M,
               "planet radius (m)": fdm["inertial/sea-level-radius_ft"] * FT_M}
        want = dict(zip(got, (v.mass_kg, *v.inertia_kg_m2, gravity_m_s2, EARTH_RADIUS_M)))
        # 1e-12 relative: the planet radius must be right to ~1e-5 m (see model.planet_xml)
        bad = [f"{k} {got[k]:.12g} != {want[k]:.12g}" for k in got
               if not np.isclose(got[k], want[k], rtol=1e-12 if "radius" in k else 1e-6, atol=0.0)]
        if bad:
            raise PluginError("the generated JSBSim model does not match the vehicle: " + ", ".join(bad))


@numba.njit(cache=True)
def _wrench_kernel(forces, torques, out):
    """Rotor forces (N, n_rotors, 3) and pure torques (N, 3), body FLU, SI -> JSBSim's FRD
    pounds-force and pound-feet, one row per environment (the STEP_PROPS order)."""
    nr = forces.shape[1]
    for i in range(forces.shape[0]):
        for r in range(nr):
            out[i, 3 * r] = forces[i, r, 0] / LBF_N
            out[i, 3 * r + 1] = (forces[i, r, 1] * -1.0) / LBF_N
            out[i, 3 * r + 2] = (forces[i, r, 2] * -1.0) / LBF_N
        out[i, 3 * nr] = torques[i, 0] / LBF_FT_N_M
        out[i, 3 * nr + 1] = (torques[i, 1] * -1.0) / LBF_FT_N_M
        out[i, 3 * nr + 2] = (torques[i, 2] * -1.0) / LBF_FT_N_M


@numba.njit(cache=True)
def _state_kernel(raw, origin, basis, position, quat, velocity, omega):
    """STATE_PROPS rows (ECEF ft, NED/FRD Euler rad, NED ft/s, FRD rad/s) -> env-local ENU
    position (m), FLU-to-ENU quaternion, ENU velocity (m/s), FLU rates: the compiled form of
    ``LocalTangentPlane.ecef_to_enu``, ``frames.quat_enu_flu_from_ned_euler`` and the swaps."""
    for i in range(raw.shape[0]):
        d0 = raw[i, 0] * FT_M - origin[0]
        d1 = raw[i, 1] * FT_M - origin[1]
        d2 = raw[i, 2] * FT_M - origin[2]
        for r in range(3):
            position[i, r] = d0 * basis[r, 0] + d1 * basis[r, 1] + d2 * basis[r, 2]
        h0 = raw[i, 3] * 0.5 + 0.0
        h1 = raw[i, 4] * -0.5 + 0.0
        h2 = raw[i, 5] * -0.5 + math.pi / 4
        cr, cp, cy = math.cos(h0), math.cos(h1), math.cos(h2)
        sr, sp, sy = math.sin(h0), math.sin(h1), math.sin(h2)
        crcp, srcp, crsp, srsp = cr * cp, sr * cp, cr * sp, sr * sp
        quat[i, 0] = crcp * cy + srsp * sy
        quat[i, 1] = srcp * cy - crsp * sy
        quat[i, 2] = crsp * cy + srcp * sy
        quat[i, 3] = crcp * sy - srsp * cy
        velocity[i, 0] = raw[i, 7] * FT_M
        velocity[i, 1] = raw[i, 6] * FT_M
        velocity[i, 2] = raw[i, 8] * -FT_M
        omega[i, 0] = raw[i, 9] * 1.0
        omega[i, 1] = raw[i, 10] * -1.0
        omega[i, 2] = raw[i, 11] * -1.0
