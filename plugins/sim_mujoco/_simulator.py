"""The batched MuJoCo simulator: N vehicles and N platforms advanced by one mj_step.

Hot paths (``step``, ``vehicle_state``, ``contacts``) touch MuJoCo memory only through numpy
views created once at construction, so a step costs a handful of numpy calls whatever N is.
"""

from __future__ import annotations

import ctypes
import functools
import glob
import os
from typing import Any

import numpy as np

from landing.deck import pose_deck_geoms
from landing.errors import ArtifactError, ConfigError, PluginError
from landing.types import BodyWrench, PlatformState, VehicleState, check_deck_tilt
from landing.vehicle.fastpath import CompiledStep, DeckPose

__all__ = ["MujocoSimulator"]


class MujocoSimulator:
    """N landing environments in one MuJoCo model (see ``_mjcf`` for the layout).

    Callers see env-local world coordinates (ENU): the grid offset of each environment is
    added on the way in (reset) and removed on the way out (vehicle_state). Platform slide
    joints are zero at the environment origin, so their qpos already is env-local.

    Attributes:
        n_envs: N.
        timestep_s: physics step (s).
        features: ``{"contact", "contact_force", "mass-properties", "state", "compiled_step"}`` (the last
            only where the MuJoCo shared library is found next to the Python bindings).
        env_offsets_m: (N, 3) world offset of each environment inside the MuJoCo model.
    """

    features = frozenset({"contact", "contact_force", "mass-properties", "state", "compiled_step"})

    def __init__(self, mujoco: Any, model: Any, *, n_envs: int, timestep_s: float,
                 offsets_m: np.ndarray) -> None:
        self._mj = mujoco
        self._m = model
        self._d = mujoco.MjData(model)
        self.n_envs = n = int(n_envs)
        self.timestep_s = float(timestep_s)
        self.env_offsets_m = np.array(offsets_m, dtype=float)
        self.env_offsets_m.setflags(write=False)
        self._has_offsets = bool(np.any(self.env_offsets_m))
        self._check_layout()
        d = self._d
        # Views into MuJoCo memory (slices of contiguous buffers, hence views, not copies).
        self._qpos_veh = d.qpos[:7 * n].reshape(n, 7)
        self._qvel_veh = d.qvel[:6 * n].reshape(n, 6)
        self._qpos_plat = d.qpos[7 * n:10 * n].reshape(n, 3)
        self._qvel_plat = d.qvel[6 * n:9 * n].reshape(n, 3)
        self._xmat_veh = d.xmat[1:n + 1].reshape(n, 3, 3)
        xfrc = d.xfrc_applied[1:n + 1]
        self._xfrc_veh = xfrc
        # (N, 3, 1) column views so that np.matmul writes the rotated wrench in place.
        self._xfrc_force = xfrc[:, 0:3, None]
        self._xfrc_torque = xfrc[:, 3:6, None]
        self._warm_veh = d.qacc_warmstart[:6 * n].reshape(n, 6)
        self._warm_plat = d.qacc_warmstart[6 * n:9 * n].reshape(n, 3)
        # the platforms' touch sensors (one scalar each, in env order): vehicle-platform normal force
        self._touch = d.sensordata[:n]
        # Contact lookup: geom id -> env index of the vehicle box / platform box (-1 otherwise).
        self._geom_vehicle_env = np.full(model.ngeom, -1, dtype=np.int64)
        self._geom_platform_env = np.full(model.ngeom, -1, dtype=np.int64)
        for i in range(n):
            self._geom_vehicle_env[model.geom(f"vehicle{i}_box").id] = i
            self._geom_platform_env[model.geom(f"platform{i}_box").id] = i
        # A tilted deck: the platform body only slides (3 joints, so a level deck's numbers stay
        # what they were), and its box geom and touch site are turned about the platform origin
        # in the body frame (model.geom_quat / geom_pos, read by every collision pass).
        self._deck_geoms = np.array([model.geom(f"platform{i}_box").id for i in range(n)], dtype=np.int64)
        self._deck_sites = np.array([model.site(f"platform{i}_touch").id for i in range(n)], dtype=np.int64)
        self._deck_centre = model.geom_pos[self._deck_geoms].copy()  # (0, 0, h/2) of each box
        self._deck_half_m = float(model.geom_size[self._deck_geoms[0], 0]) if n else 0.0
        self._deck_top_m = float(2 * model.geom_size[self._deck_geoms[0], 2]) if n else 0.0
        self._tilted = False
        self._unframed = False
        # mj_step split in two so that the wrench is rotated with the attitude of *this* step:
        # after a plain mj_step, d.xmat still holds the pre-integration attitude.
        self._step1 = mujoco.mj_step1
        self._step2 = mujoco.mj_step2
        self._c_steps = _c_step_functions(mujoco)
        self._contact_bit = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        self._skipping = False
        self._contact_margin_m = float(np.max(model.geom_margin)) if model.ngeom else 0.0
        if self._c_steps is None:
            self.features = frozenset({"contact", "contact_force", "mass-properties", "state"})
        mujoco.mj_forward(self._m, self._d)

    # ------------------------------------------------------------------ construction checks

    def _check_layout(self) -> None:
        """Guard the index arithmetic the views rely on (a bug, not a user error, if violated)."""
        m, n = self._m, self.n_envs
        ok = m.nbody == 2 * n + 1 and m.nq == 10 * n and m.nv == 9 * n
        ok = ok and all(m.body(f"vehicle{i}").id == 1 + i and m.body(f"platform{i}").id == 1 + n + i
                        for i in range(n))
        ok = ok and all(m.jnt_qposadr[m.joint(f"vehicle{i}_free").id] == 7 * i and
                        m.jnt_qposadr[m.joint(f"platform{i}_x").id] == 7 * n + 3 * i
                        for i in range(n))
        if not ok:
            raise PluginError("sim_mujoco: generated model does not have the expected body/joint "
                              "layout; this is a bug in landing.plugins.sim_mujoco")

    # ------------------------------------------------------------------ Simulator protocol

    def reset(self, mask: np.ndarray, vehicle: VehicleState, platform: PlatformState) -> None:
        """Place the masked environments at the given states; the others are untouched.

        Args:
            mask: (N,) bool.
            vehicle: rows of N; position env-local world ENU (m), quaternion w-first
                (normalised here), world linear velocity (m/s), body angular velocity (rad/s).
            platform: rows of N; position (m) and velocity (m/s) of the platform origin.
        """
        n = self.n_envs
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != (n,):
            raise ConfigError(f"reset mask must have shape ({n},), got {mask.shape}")
        idx = np.flatnonzero(mask)
        if idx.size:
            for name, arr, width in (("vehicle.position_m", vehicle.position_m, 3),
                                     ("vehicle.quaternion_wxyz", vehicle.quaternion_wxyz, 4),
                                     ("vehicle.velocity_m_s", vehicle.velocity_m_s, 3),
                                     ("vehicle.angular_velocity_rad_s",
                                      vehicle.angular_velocity_rad_s, 3),
                                     ("platform.position_m", platform.position_m, 3),
                                     ("platform.velocity_m_s", platform.velocity_m_s, 3)):
                if np.shape(arr) != (n, width):
                    raise ConfigError(f"reset: {name} must have shape ({n}, {width}), "
                                      f"got {np.shape(arr)}")
            q = np.asarray(vehicle.quaternion_wxyz, dtype=float)[idx]
            q = q / np.linalg.norm(q, axis=1, keepdims=True)
            self._qpos_veh[idx, 0:3] = np.asarray(vehicle.position_m, float)[idx] + self.env_offsets_m[idx]
            self._qpos_veh[idx, 3:7] = q
            self._qvel_veh[idx, 0:3] = np.asarray(vehicle.velocity_m_s, float)[idx]
            self._qvel_veh[idx, 3:6] = np.asarray(vehicle.angular_velocity_rad_s, float)[idx]
            self._qpos_plat[idx] = np.asarray(platform.position_m, float)[idx]
            self._qvel_plat[idx] = np.asarray(platform.velocity_m_s, float)[idx]
            if not platform.level or self._tilted:
                self._set_deck(platform, idx)
            self._xfrc_veh[idx] = 0.0
            # The solver warm start is the only history MuJoCo keeps; clearing it makes a reset
            # environment's episode independent of its previous one.
            self._warm_veh[idx] = 0.0
            self._warm_plat[idx] = 0.0
        if self._skipping:
            self.skip_contacts(False)
        self._mj.mj_forward(self._m, self._d)

    def step(self, wrench: BodyWrench, platform: PlatformState) -> None:
        """Advance all N environments by ``timestep_s`` with one MuJoCo step.

        Args:
            wrench: only the reduced form is used: ``force_world_n`` / ``torque_world_nm``
                when both are given, else ``force_body_n`` / ``torque_body_nm`` (N, 3, body
                frame FLU) rotated here; all about the body origin (the centre of mass).
            platform: prescribed (N, 3) ``position_m`` and ``velocity_m_s`` at the start of the
                step, written into the platform slide joints. The prescribed velocity is what
                lets friction carry a vehicle resting on the platform. A tilted deck
                (``quaternion_wxyz``, ``angular_velocity_rad_s``) turns the platform box about
                its origin (:meth:`_set_deck`).
        """
        self._qpos_plat[...] = platform.position_m
        self._qvel_plat[...] = platform.velocity_m_s
        if not platform.level or self._tilted:
            self._set_deck(platform, slice(None))
        if self._skipping:
            self.skip_contacts(False)
        m, d = self._m, self._d
        self._step1(m, d)
        force_world = wrench.force_world_n
        torque_world = wrench.torque_world_nm
        if force_world is not None and torque_world is not None:
            # The core already rotated the wrench with the attitude of vehicle_state(), which is
            # the attitude of this step: use it and skip two matmuls.
            self._xfrc_veh[:, 0:3] = force_world
            self._xfrc_veh[:, 3:6] = torque_world
        else:
            # xfrc_applied is a world-frame wrench at the body CoM: rotate body -> world with
            # the attitude mj_step1 just computed.
            np.matmul(self._xmat_veh, wrench.force_body_n[:, :, None], out=self._xfrc_force)
            np.matmul(self._xmat_veh, wrench.torque_body_nm[:, :, None], out=self._xfrc_torque)
        self._step2(m, d)

    def _set_deck(self, platform: PlatformState, rows: Any) -> None:
        """Tilt the platform boxes of ``rows`` to the deck attitude (a level deck: back to level).

        The box and its touch site turn about the platform origin (geom pose in the body frame).
        The slide joints only carry a translation, so the deck's rotation enters the contact
        through the platform's velocity: it is set to the velocity of the deck's material point
        under the vehicle (``v_o + omega x r``, r from the origin to the foot of the vehicle's
        centre on the deck top), exact at that point and off by ``|omega|`` times the distance
        for the other contact points (the vehicle's half diagonal, about 0.2 m).
        """
        check_deck_tilt(platform, where="sim_mujoco")
        self._unframe_decks()
        rows_idx = np.arange(self.n_envs)[rows]
        f = np.ascontiguousarray
        pose_deck_geoms(rows_idx, f(platform.attitude_wxyz(), dtype=float), f(platform.angular_velocity(), dtype=float),
                        f(platform.position_m, dtype=float), f(platform.velocity_m_s, dtype=float),
                        self._qpos_veh[:, 0:3] - self.env_offsets_m, self._m.geom_quat, self._m.geom_pos,
                        self._m.site_quat, self._m.site_pos, self._deck_geoms, self._deck_sites, self._deck_centre,
                        self._deck_top_m, self._deck_half_m, self._qvel_plat)
        m = self._m
        self._tilted = bool(np.any(m.geom_quat[self._deck_geoms, 1:]))

    def _fused_tilt(self) -> None:
        """The fused loop is about to tilt the decks (:class:`landing.vehicle.fastpath.DeckPose`)."""
        self._unframe_decks()
        self._tilted = True

    def _unframe_decks(self) -> None:
        # MuJoCo copies the body's rotation to a geom compiled "in the body's frame"
        # (geom_sameframe): such a geom would ignore geom_quat, so mark it as a general frame
        # (once, at the first tilt: a never tilted model stays as compiled)
        if not self._unframed:
            self._m.geom_sameframe[self._deck_geoms] = 0
            self._m.site_sameframe[self._deck_sites] = 0
            self._unframed = True

    def vehicle_state(self) -> VehicleState:
        """Current vehicle states (fresh arrays, env-local world ENU; angular velocity body FLU)."""
        q, v = self._qpos_veh, self._qvel_veh
        pos = q[:, 0:3] - self.env_offsets_m if self._has_offsets else q[:, 0:3].copy()
        return VehicleState(pos, q[:, 3:7].copy(), v[:, 0:3].copy(), v[:, 3:6].copy())

    def contacts(self) -> np.ndarray:
        """(N,) bool: vehicle box i touches platform box i.

        MuJoCo detects contacts at the start of a step, so after ``step`` this reports the
        contacts at the beginning of the last step (one physics step old); after ``reset`` it
        reports the reset state.
        """
        out = np.zeros(self.n_envs, dtype=bool)
        ncon = self._d.ncon
        if ncon:
            g = self._d.contact.geom[:ncon]
            ve, pe = self._geom_vehicle_env[g], self._geom_platform_env[g]
            hit_a = (ve[:, 0] >= 0) & (ve[:, 0] == pe[:, 1])
            hit_b = (ve[:, 1] >= 0) & (ve[:, 1] == pe[:, 0])
            out[ve[hit_a, 0]] = True
            out[ve[hit_b, 1]] = True
        return out

    def contact_forces(self) -> np.ndarray:
        """(N,) normal force (N, >= 0) of vehicle i on platform i during the last step: the
        platform's MuJoCo touch sensor, computed inside the step (after a reset: at the reset state)."""
        return self._touch.copy()

    def skip_contacts(self, skip: bool) -> None:
        """Skip (True) or run (False) MuJoCo's collision detection in the following steps.

        Only for steps in which no geom pair can come within its contact margin (the caller's
        guarantee, e.g. the fused loop's bound on how far each vehicle can fall in one agent
        interval): then the detection finds nothing, so skipping it changes no number, and it
        is a third of the engine's step (broad phase over every body, box-plane tests).
        :meth:`step` and :meth:`reset` turn detection back on.
        """
        skip = bool(skip)
        if skip != self._skipping:
            opt = self._m.opt
            opt.disableflags = (opt.disableflags | self._contact_bit) if skip else (opt.disableflags & ~self._contact_bit)
            self._skipping = skip

    def compiled_step(self) -> CompiledStep:
        """The step as MuJoCo's C entry points and views of mjData, for the core's fused loop
        (:mod:`landing.fastpath`): the same two-phase step as :meth:`step`."""
        if self._c_steps is None:
            raise PluginError("sim_mujoco: the MuJoCo shared library was not found next to the "
                              "bindings, so there is no compiled step; use step()")
        return CompiledStep(self._c_steps[0], self._c_steps[1], self._m._address, self._d._address,
                            self._qpos_veh, self._qvel_veh, self._qpos_plat, self._qvel_plat,
                            self._xfrc_veh, self.env_offsets_m, self.skip_contacts, self._contact_margin_m,
                            self._touch, DeckPose(self._m.geom_quat, self._m.geom_pos, self._m.site_quat,
                                                  self._m.site_pos, self._deck_geoms, self._deck_sites,
                                                  self._deck_centre, self._fused_tilt))

    def engine_step(self) -> Any:
        """A zero-argument callable doing one bare ``mj_step`` of the whole model (the engine's
        own step rate, the baseline of ``landing bench``); applied wrenches are held."""
        return functools.partial(self._mj.mj_step, self._m, self._d)

    def set_mass_properties(self, mask: np.ndarray, mass_kg: np.ndarray, inertia_kg_m2: np.ndarray) -> None:
        """Masked vehicles' mass (m,) and principal inertia (m, 3) from now on (randomization)."""
        ids = 1 + np.flatnonzero(np.asarray(mask, dtype=bool))
        self._m.body_mass[ids] = mass_kg
        self._m.body_inertia[ids] = inertia_kg_m2

    def close(self) -> None:
        """Drop the MuJoCo model and data (views included); the simulator is unusable after."""
        for name in ("_qpos_veh", "_qvel_veh", "_qpos_plat", "_qvel_plat", "_xmat_veh", "_touch",
                     "_xfrc_veh", "_xfrc_force", "_xfrc_torque", "_warm_veh", "_warm_plat",
                     "_d", "_m"):
            setattr(self, name, None)

    # ------------------------------------------------------------------ checkpoints
    def get_state(self) -> dict[str, np.ndarray]:
        """Everything MuJoCo needs to continue exactly (``mjSTATE_INTEGRATION``: time, qpos,
        qvel, act, warm start, controls, applied forces, mocap, user data, plugin state), for
        a checkpoint that resumes to the last digit (:mod:`landing.snapshot`), and the bodies'
        masses and inertias (a randomized episode's, :meth:`set_mass_properties`)."""
        mj = self._mj
        spec = mj.mjtState.mjSTATE_INTEGRATION
        out = np.empty(mj.mj_stateSize(self._m, spec))
        mj.mj_getState(self._m, self._d, out, spec)
        return {"integration": out, "body_mass": self._m.body_mass.copy(), "body_inertia": self._m.body_inertia.copy()}

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        """Restore :meth:`get_state` into this simulator's ``MjData`` (in place: the compiled
        step and the views into MuJoCo memory stay valid)."""
        mj = self._mj
        spec = mj.mjtState.mjSTATE_INTEGRATION
        data = np.ascontiguousarray(state["integration"], dtype=float)
        if data.shape != (mj.mj_stateSize(self._m, spec),):
            raise ArtifactError(f"a MuJoCo state of {data.shape} does not fit this model's "
                                f"{mj.mj_stateSize(self._m, spec)} values")
        mj.mj_setState(self._m, self._d, data, spec)
        for key in ("body_mass", "body_inertia"):  # in place: the model stays the one the step uses
            if key in state:
                getattr(self._m, key)[:] = np.asarray(state[key], dtype=float)

    # ------------------------------------------------------------------ extras

    def platform_position_m(self) -> np.ndarray:
        """(N, 3) platform origins as simulated (env-local world frame), for checks and viewers."""
        return self._qpos_plat.copy()

    def platform_quaternion_wxyz(self) -> np.ndarray:
        """(N, 4) deck attitudes as simulated (the platform boxes' rotation), for checks and viewers."""
        return self._m.geom_quat[self._deck_geoms].copy()

    @property
    def mj_model(self) -> Any:
        """The underlying ``mujoco.MjModel`` (read it, e.g. for a viewer; do not edit)."""
        return self._m

    @property
    def mj_data(self) -> Any:
        """The underlying ``mujoco.MjData`` (world coordinates include ``env_offsets_m``)."""
        return self._d


@functools.lru_cache(maxsize=1)
def _c_step_functions(mujoco: Any) -> tuple[Any, Any] | None:
    """``mj_step1`` / ``mj_step2`` of the shared library the bindings load, as ctypes functions
    ``void (size_t model, size_t data)`` (pointers passed as integers), or None if not found."""
    found = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco*")))
    if not found:
        return None
    try:
        lib = ctypes.CDLL(found[0])
    except OSError:
        return None
    proto = ctypes.CFUNCTYPE(None, ctypes.c_size_t, ctypes.c_size_t)
    return (proto(ctypes.cast(lib.mj_step1, ctypes.c_void_p).value),
            proto(ctypes.cast(lib.mj_step2, ctypes.c_void_p).value))
