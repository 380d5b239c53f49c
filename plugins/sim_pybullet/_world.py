"""The PyBullet world: N vehicles and N platforms in one DIRECT client.

All environments share one client so that one ``stepSimulation`` advances them all; per step
the Python cost is then a handful of calls per environment (two for the vehicle wrench, three for
the platform), which is what dominates at these body counts. Environments sit on a grid
``env_spacing_m`` apart and collision filter bits keep them from touching even if a vehicle
strays; the grid offsets are added and removed here, so callers only see env-local coordinates.
"""

from __future__ import annotations

import os
import tempfile
import weakref
from types import ModuleType
from typing import Any

import numba
import numpy as np

from landing import BodyWrench, PlatformGeometry, PlatformState, VehicleParams, VehicleState, check_deck_tilt
from landing.deck import deck_matrix
from landing.errors import LandingError
from landing.rotation import rotate, rotation_into, wxyz_to_xyzw, xyzw_to_wxyz

from ._urdf import vehicle_urdf

__all__ = ["PybulletSimulator"]

# Collision filtering: env (row, col) gets bit (row % 5) * 6 + (col % 6), so two environments
# sharing a bit are at least five grid cells apart; bit 30 is the ground. A platform's mask
# leaves out the ground bit because the platform box stands on z = 0 and is held up by its
# cancelled weight, not by ground contact (which would add friction against its motion).
_GRID_ROWS, _GRID_COLS = 5, 6
_GROUND_BIT = 1 << 30
_IDENTITY_XYZW = (0.0, 0.0, 0.0, 1.0)
_ZERO3 = (0.0, 0.0, 0.0)


def _env_bit(index: int, columns: int) -> int:
    row, col = divmod(index, columns)
    return 1 << ((row % _GRID_ROWS) * _GRID_COLS + (col % _GRID_COLS))


class PybulletSimulator:
    """N vehicles and N platforms integrated by PyBullet (satisfies :class:`landing.Simulator`).

    Built by ``make_simulator``; see that function for the arguments. Besides the Protocol it
    offers :meth:`platform_state`, the platform bodies as the engine has them.
    """

    features = frozenset({"contact", "contact_force", "mass-properties"})

    def __init__(self, pb: ModuleType, *, n_envs: int, vehicle: VehicleParams,
                 platform: PlatformGeometry, timestep_s: float, gravity_m_s2: float,
                 solver_iterations: int, friction_coefficient: float, restitution: float,
                 env_spacing_m: float) -> None:
        self.n_envs = int(n_envs)
        self.timestep_s = float(timestep_s)
        self._pb = pb
        self._client = pb.connect(pb.DIRECT)
        if self._client < 0:
            raise LandingError("pybullet could not open a DIRECT physics client")
        # Disconnect even if close() is never called (the finalizer holds no reference to self).
        self._finalizer = weakref.finalize(self, _disconnect, pb, self._client)
        cid = self._client
        pb.setPhysicsEngineParameter(fixedTimeStep=self.timestep_s, numSubSteps=0,
                                     numSolverIterations=int(solver_iterations),
                                     deterministicOverlappingPairs=1, physicsClientId=cid)
        pb.setGravity(0.0, 0.0, -float(gravity_m_s2), physicsClientId=cid)

        columns = int(np.ceil(np.sqrt(self.n_envs)))
        rows, cols = np.divmod(np.arange(self.n_envs), columns)
        self._offset = np.stack([cols * env_spacing_m, rows * env_spacing_m,
                                 np.zeros(self.n_envs)], axis=1).astype(float)
        # PyBullet places a body by its centre of mass: the platform box's is half-way up.
        self._platform_com = self._offset + np.array([0.0, 0.0, platform.top_height_m / 2])
        self._platform_mass_kg = float(platform.mass_kg)
        self._gravity = np.array([0.0, 0.0, float(gravity_m_s2)])

        self._ground = self._make_ground()
        self._vehicles = self._load_vehicles(vehicle, friction_coefficient, restitution)
        self._platforms = self._make_platforms(platform)
        for i in range(self.n_envs):
            bit = _env_bit(i, columns)
            pb.setCollisionFilterGroupMask(self._vehicles[i], -1, bit, bit | _GROUND_BIT,
                                           physicsClientId=cid)
            pb.setCollisionFilterGroupMask(self._platforms[i], -1, bit, bit, physicsClientId=cid)
        self._state: VehicleState | None = None  # cache; None = must read the engine
        self._last_accel = np.zeros((self.n_envs, 3))
        self._moved = np.zeros(self.n_envs, dtype=bool)  # reset since the last step
        self._step_buf = np.zeros((self.n_envs, 15))  # force, torque, platform pos, vel, drive
        # contact queries only where one is possible: the vehicle's centre within its collision
        # box's half diagonal (plus a margin) of its platform's top, from the state after a step
        self._reach_m = float(np.linalg.norm(np.asarray(vehicle.collision_box_m, dtype=float) / 2)) + 0.05
        self._top_m = float(platform.top_height_m)
        self._plat_z = np.zeros(self.n_envs)
        # a tilted deck's highest point above its level top (0 while level: _near as before)
        self._plat_lift = np.zeros(self.n_envs)
        self._half_m = float(platform.size_xy_m) / 2
        self._tilted = False

    # ------------------------------------------------------------------ construction

    def _make_ground(self) -> int:
        pb, cid = self._pb, self._client
        shape = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=cid)
        ground = pb.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=shape,
                                    physicsClientId=cid)
        # Friction and restitution 1 on the ground and platforms, so that the vehicle's values are
        # the pair's: Bullet multiplies the two bodies' coefficients.
        pb.changeDynamics(ground, -1, lateralFriction=1.0, restitution=1.0, physicsClientId=cid)
        pb.setCollisionFilterGroupMask(ground, -1, _GROUND_BIT, -1, physicsClientId=cid)
        return ground

    def _load_vehicles(self, vehicle: VehicleParams, friction: float, restitution: float) -> list[int]:
        pb, cid = self._pb, self._client
        ids = []
        # The file is only needed while loading: PyBullet keeps the parsed model in memory.
        with tempfile.TemporaryDirectory(prefix="landing_pybullet_") as tmp:
            path = os.path.join(tmp, "hummingbird.urdf")
            with open(path, "w", encoding="utf-8") as fh:
                fh.write(vehicle_urdf(vehicle))
            for i in range(self.n_envs):
                body = pb.loadURDF(path, basePosition=(self._offset[i] + [0.0, 0.0, 1.0]).tolist(),
                                   flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
                # PyBullet's default damping (0.04) and sleeping would falsify free flight.
                pb.changeDynamics(body, -1, linearDamping=0.0, angularDamping=0.0,
                                  lateralFriction=friction, restitution=restitution,
                                  activationState=pb.ACTIVATION_STATE_DISABLE_SLEEPING,
                                  physicsClientId=cid)
                ids.append(body)
        return ids

    def _make_platforms(self, platform: PlatformGeometry) -> list[int]:
        # A dynamic (heavy) body whose pose AND velocity are reset every step: only a body with a
        # velocity gives the contact the surface velocity that carries a landed vehicle; a static
        # body teleported with resetBasePositionAndOrientation slides out from under it.
        pb, cid = self._pb, self._client
        half = [platform.size_xy_m / 2, platform.size_xy_m / 2, platform.top_height_m / 2]
        shape = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=cid)
        ids = []
        for i in range(self.n_envs):
            body = pb.createMultiBody(baseMass=float(platform.mass_kg), baseCollisionShapeIndex=shape,
                                      basePosition=self._platform_com[i].tolist(),
                                      physicsClientId=cid)
            pb.changeDynamics(body, -1, linearDamping=0.0, angularDamping=0.0, lateralFriction=1.0,
                              restitution=1.0,
                              activationState=pb.ACTIVATION_STATE_DISABLE_SLEEPING,
                              physicsClientId=cid)
            ids.append(body)
        return ids

    # ------------------------------------------------------------------ Simulator Protocol

    def reset(self, mask: np.ndarray, vehicle: VehicleState, platform: PlatformState) -> None:
        """Place the environments where ``mask`` (N,) is True at the given env-local states."""
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != (self.n_envs,):
            raise ValueError(f"reset mask has shape {mask.shape}, expected ({self.n_envs},)")
        idx = np.flatnonzero(mask)
        if idx.size == 0:
            return
        pb, cid = self._pb, self._client
        q = np.asarray(vehicle.quaternion_wxyz, dtype=float)[idx]
        q = q / np.linalg.norm(q, axis=-1, keepdims=True)
        pos = (np.asarray(vehicle.position_m, dtype=float)[idx] + self._offset[idx]).tolist()
        orn = wxyz_to_xyzw(q).tolist()
        vel = np.asarray(vehicle.velocity_m_s, dtype=float)[idx].tolist()
        # PyBullet takes the angular velocity in the world frame; ours is in the body frame.
        omega = rotate(q, np.asarray(vehicle.angular_velocity_rad_s, dtype=float)[idx]).tolist()
        ppos = (np.asarray(platform.position_m, dtype=float)[idx] + self._platform_com[idx]).tolist()
        pvel = np.asarray(platform.velocity_m_s, dtype=float)[idx].tolist()
        for k, i in enumerate(idx.tolist()):
            pb.resetBasePositionAndOrientation(self._vehicles[i], pos[k], orn[k], physicsClientId=cid)
            pb.resetBaseVelocity(self._vehicles[i], vel[k], omega[k], physicsClientId=cid)
            pb.resetBasePositionAndOrientation(self._platforms[i], ppos[k], _IDENTITY_XYZW,
                                               physicsClientId=cid)
            pb.resetBaseVelocity(self._platforms[i], pvel[k], _ZERO3, physicsClientId=cid)
        if not platform.level or self._tilted:
            self._place_decks(platform, idx, drive=False)
        self._last_accel[idx] = np.asarray(platform.acceleration_m_s2, dtype=float)[idx]
        self._plat_z = self._plat_z.copy()
        self._plat_z[idx] = np.asarray(platform.position_m, dtype=float)[idx, 2]
        # Their contact manifolds now describe the old placement. (performCollisionDetection
        # would refresh them but can perturb the other environments' warm-started contacts.)
        self._moved[idx] = True
        self._state = None

    def step(self, wrench: BodyWrench, platform: PlatformState) -> None:
        """Advance all N environments by ``timestep_s`` under a body-frame wrench.

        The reduced wrench (``force_body_n``, ``torque_body_nm`` about the body origin, which is
        the centre of mass) is applied in the link frame; PyBullet clears external forces after
        every ``stepSimulation``, so this applies them anew each step. Each platform is first set
        to the prescribed pose and velocity.
        """
        n = self.n_envs
        self._last_accel = np.asarray(platform.acceleration_m_s2, dtype=float).reshape(n, 3)
        self._plat_z = np.asarray(platform.position_m, dtype=float).reshape(n, 3)[:, 2]
        if not platform.level or self._tilted:
            self._step_tilted(wrench, platform)
            return
        # One compiled pass packs what the per-body calls take (the numpy operations per step
        # cost more than the calls at small N). The platform's drive cancels its weight and
        # gives it the prescribed acceleration, so that within the step its surface moves as
        # prescribed (to the solver's reaction to the vehicle).
        _pack_step(np.asarray(wrench.force_body_n, dtype=float).reshape(n, 3),
                   np.asarray(wrench.torque_body_nm, dtype=float).reshape(n, 3),
                   np.asarray(platform.position_m, dtype=float).reshape(n, 3),
                   np.asarray(platform.velocity_m_s, dtype=float).reshape(n, 3), self._last_accel,
                   self._platform_com, self._gravity, self._platform_mass_kg, self._step_buf)
        rows = self._step_buf.tolist()
        pb, cid = self._pb, self._client
        # Bound methods and constants in locals: this loop is the per-step Python cost.
        apply_force, apply_torque = pb.applyExternalForce, pb.applyExternalTorque
        reset_pose, reset_vel = pb.resetBasePositionAndOrientation, pb.resetBaseVelocity
        link, vehicles, platforms = pb.LINK_FRAME, self._vehicles, self._platforms
        for i in range(n):
            plat, row = platforms[i], rows[i]
            reset_pose(plat, row[6:9], _IDENTITY_XYZW, physicsClientId=cid)
            reset_vel(plat, row[9:12], _ZERO3, physicsClientId=cid)
            # The platform is never rotated, so its link frame has the world's axes.
            apply_force(plat, -1, row[12:15], _ZERO3, link, physicsClientId=cid)
            apply_force(vehicles[i], -1, row[0:3], _ZERO3, link, physicsClientId=cid)
            apply_torque(vehicles[i], -1, row[3:6], link, physicsClientId=cid)
        pb.stepSimulation(physicsClientId=cid)
        self._state = None
        self._moved[:] = False

    def _place_decks(self, platform: PlatformState, rows: np.ndarray, *, drive: bool) -> None:
        """Pose and velocity of the platform bodies of ``rows`` for a tilted (or rotating) deck,
        and with ``drive`` the force that cancels its weight and gives it the prescribed
        acceleration (in the link frame, which now turns with the deck).

        The body turns about the platform origin: its centre of mass (half-way up the box, the
        point PyBullet places) is at ``o + R c`` with ``c = (0, 0, h/2)`` and moves with
        ``v_o + omega x R c``; its angular velocity is the deck's, so the contact sees the
        surface velocity ``v_o + omega x r`` at every contact point.
        """
        check_deck_tilt(platform, where="sim_pybullet")
        pb, cid = self._pb, self._client
        if not self._tilted:
            # a tilted box reaches below z = 0, and Bullet lets the ground (a static plane) push
            # on it despite the filter masks: turn that pair off (only from the first tilt on, so
            # that a level world keeps its numbers)
            for body in self._platforms:
                pb.setCollisionFilterPair(self._ground, body, -1, -1, 0, physicsClientId=cid)
        rows = np.asarray(rows)
        f = np.ascontiguousarray
        buf = np.empty((self.n_envs, 16))
        lift = self._plat_lift.copy()
        _pack_tilted(rows, f(platform.attitude_wxyz(), dtype=float), f(platform.angular_velocity(), dtype=float),
                     f(platform.position_m, dtype=float), f(platform.velocity_m_s, dtype=float),
                     f(platform.acceleration_m_s2, dtype=float), self._offset, self._top_m, self._half_m,
                     self._gravity, self._platform_mass_kg, buf, lift)
        self._plat_lift = lift
        table = buf.tolist()
        link = pb.LINK_FRAME
        for i in rows.tolist():
            row = table[i]
            pb.resetBasePositionAndOrientation(self._platforms[i], row[0:3], row[3:7], physicsClientId=cid)
            pb.resetBaseVelocity(self._platforms[i], row[7:10], row[10:13], physicsClientId=cid)
            if drive:
                pb.applyExternalForce(self._platforms[i], -1, row[13:16], _ZERO3, link, physicsClientId=cid)
        self._tilted = bool(np.any(self._plat_lift != 0.0)) or not platform.level

    def _step_tilted(self, wrench: BodyWrench, platform: PlatformState) -> None:
        """:meth:`step` with the decks tilted (or back to level after a tilt): the platforms
        posed by :meth:`_place_decks`, the vehicles' wrench as in the level step."""
        n = self.n_envs
        self._place_decks(platform, np.arange(n), drive=True)
        pb, cid = self._pb, self._client
        force = np.asarray(wrench.force_body_n, dtype=float).reshape(n, 3).tolist()
        torque = np.asarray(wrench.torque_body_nm, dtype=float).reshape(n, 3).tolist()
        for i in range(n):
            pb.applyExternalForce(self._vehicles[i], -1, force[i], _ZERO3, pb.LINK_FRAME, physicsClientId=cid)
            pb.applyExternalTorque(self._vehicles[i], -1, torque[i], pb.LINK_FRAME, physicsClientId=cid)
        pb.stepSimulation(physicsClientId=cid)
        self._state = None
        self._moved[:] = False

    def vehicle_state(self) -> VehicleState:
        """Env-local vehicle states (read from the engine once per step, then cached)."""
        if self._state is None:
            pb, cid = self._pb, self._client
            get_pose, get_vel = pb.getBasePositionAndOrientation, pb.getBaseVelocity
            raw = []
            for body in self._vehicles:
                pos, orn = get_pose(body, physicsClientId=cid)
                lin, ang = get_vel(body, physicsClientId=cid)
                raw.append((*pos, *orn, *lin, *ang))
            n = self.n_envs
            out = (np.empty((n, 3)), np.empty((n, 4)), np.empty((n, 3)), np.empty((n, 3)))
            # env-local position, w-first quaternion, and the angular velocity PyBullet gives
            # in the world frame rotated into the body frame, in one compiled pass
            _unpack_state(np.array(raw, dtype=float), self._offset, *out)
            self._state = VehicleState(*out)
        return self._state

    def contacts(self) -> np.ndarray:
        """(N,) bool: the vehicle touches its own platform now.

        After a step these are the contact points Bullet found at the start of that step (it
        detects collisions before integrating); after a reset, the geometry of the new placement.
        """
        pb, cid = self._pb, self._client
        out = np.zeros(self.n_envs, dtype=bool)
        near = self._near()
        for i, (v, p) in enumerate(zip(self._vehicles, self._platforms)):
            if not near[i]:
                continue
            if self._moved[i]:
                # A query that leaves the world's contact manifolds alone.
                closest = pb.getClosestPoints(v, p, 0.0, physicsClientId=cid)
                out[i] = any(pt[8] <= 0.0 for pt in closest)
            else:
                out[i] = _touching(pb.getContactPoints(v, p, physicsClientId=cid))
        return out

    def contact_forces(self) -> np.ndarray:
        """(N,) normal force (N, >= 0) between vehicle i and platform i: the sum of the normal
        forces of Bullet's contact points from the last step (0 after a reset)."""
        pb, cid = self._pb, self._client
        out = np.zeros(self.n_envs)
        get = pb.getContactPoints
        near = self._near()
        for i, (v, p) in enumerate(zip(self._vehicles, self._platforms)):
            if near[i] and not self._moved[i]:
                points = get(v, p, physicsClientId=cid)
                if points:
                    out[i] = sum(pt[9] for pt in points if pt[9] > 0.0)
        return out

    def _near(self) -> np.ndarray:
        """(N,) bool: the vehicle can touch its platform (from the state after the last step or
        reset, read once and cached; far above the platform top there is nothing to query)."""
        z = self.vehicle_state().position_m[:, 2]
        top = self._plat_z + self._top_m
        if self._tilted:
            top = top + self._plat_lift
        return ~(z - self._reach_m > top)  # NaN: query

    def engine_step(self) -> Any:
        """A zero-argument callable doing one bare ``stepSimulation`` of the whole world (the
        engine's own step rate, ``landing bench``'s baseline); PyBullet clears applied forces
        after every step, so the vehicles fall."""
        import functools

        return functools.partial(self._pb.stepSimulation, physicsClientId=self._client)

    def set_mass_properties(self, mask: np.ndarray, mass_kg: np.ndarray, inertia_kg_m2: np.ndarray) -> None:
        """Masked vehicles' mass (m,) and principal inertia (m, 3) from now on (randomization)."""
        for k, i in enumerate(np.flatnonzero(np.asarray(mask, dtype=bool))):
            self._pb.changeDynamics(self._vehicles[i], -1, mass=float(mass_kg[k]),
                                    localInertiaDiagonal=[float(x) for x in inertia_kg_m2[k]],
                                    physicsClientId=self._client)

    def close(self) -> None:
        """Disconnect the PyBullet client (idempotent)."""
        self._finalizer()

    # ------------------------------------------------------------------ extras

    def platform_state(self) -> PlatformState:
        """The platform bodies as the engine has them now, env-local.

        Position and velocity are measured (after a step: the prescribed state advanced by one
        step with the prescribed acceleration); acceleration is the last prescribed one, since
        the engine does not report it.
        """
        pb, cid = self._pb, self._client
        poses = [pb.getBasePositionAndOrientation(b, physicsClientId=cid) for b in self._platforms]
        pos = np.array([p for p, _ in poses], dtype=float) - self._platform_com
        vel = np.array([pb.getBaseVelocity(b, physicsClientId=cid)[0] for b in self._platforms],
                       dtype=float)
        if not self._tilted:
            return PlatformState(pos, vel, self._last_accel.copy())
        q = xyzw_to_wxyz(np.array([o for _, o in poses], dtype=float))
        arm = deck_matrix(q) @ np.array([0.0, 0.0, self._top_m / 2])
        omega = np.array([pb.getBaseVelocity(b, physicsClientId=cid)[1] for b in self._platforms], dtype=float)
        # the origin, not the centre of mass (which the engine places)
        return PlatformState(pos + np.array([0.0, 0.0, self._top_m / 2]) - arm, vel - np.cross(omega, arm),
                             self._last_accel.copy(), q, omega)

    def __repr__(self) -> str:
        return f"PybulletSimulator(n_envs={self.n_envs}, timestep_s={self.timestep_s})"


def _touching(points: tuple[tuple[Any, ...], ...]) -> bool:
    """Whether getContactPoints' result holds a real contact.

    PyBullet also reports predictive points (within the contact threshold, not yet touching);
    only points with a normal force (index 9) or a non-positive distance (index 8) count.
    """
    return any(pt[9] > 0.0 or pt[8] <= 0.0 for pt in points)


def _world_to_body(q_xyzw: tuple[float, ...], v: tuple[float, ...]) -> tuple[float, float, float]:
    """Rotate a world vector into the body frame of unit quaternion (x, y, z, w).

    The rotation by the conjugate (w, -u): v + w t - u x t with t = 2 v x u.
    """
    ux, uy, uz, w = q_xyzw
    vx, vy, vz = v
    tx, ty, tz = 2 * (vy * uz - vz * uy), 2 * (vz * ux - vx * uz), 2 * (vx * uy - vy * ux)
    return (vx + w * tx - (uy * tz - uz * ty), vy + w * ty - (uz * tx - ux * tz),
            vz + w * tz - (ux * ty - uy * tx))


@numba.njit(cache=True)
def _pack_step(force, torque, ppos, pvel, accel, com, gravity, mass, out):
    for i in range(force.shape[0]):
        for j in range(3):
            out[i, j] = force[i, j]
            out[i, 3 + j] = torque[i, j]
            out[i, 6 + j] = ppos[i, j] + com[i, j]
            out[i, 9 + j] = pvel[i, j]
            out[i, 12 + j] = mass * (accel[i, j] + gravity[j])


@numba.njit(cache=True)
def _pack_tilted(rows, quat, omega, origin, velocity, accel, offset, top, half, gravity, mass, out, lift):
    """Per row of a tilted deck: the platform body's centre of mass ``o + R (0, 0, h/2)`` (grid
    offset added), orientation (x, y, z, w), velocity ``v_o + omega x R (0, 0, h/2)``, angular
    velocity, and its drive force in the link frame ``R^T m (a + g)``; ``lift``: the top's highest
    corner above the level top."""
    R = np.empty((3, 3))
    for i in rows:
        w, x, y, z = quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3]
        norm = np.sqrt(w * w + x * x + y * y + z * z)
        w, x, y, z = w / norm, x / norm, y / norm, z / norm
        rotation_into(w, x, y, z, R)
        ax, ay, az = R[0, 2] * top / 2, R[1, 2] * top / 2, R[2, 2] * top / 2
        out[i, 0] = origin[i, 0] + offset[i, 0] + ax
        out[i, 1] = origin[i, 1] + offset[i, 1] + ay
        out[i, 2] = origin[i, 2] + offset[i, 2] + az
        out[i, 3], out[i, 4], out[i, 5], out[i, 6] = x, y, z, w
        out[i, 7] = velocity[i, 0] + omega[i, 1] * az - omega[i, 2] * ay
        out[i, 8] = velocity[i, 1] + omega[i, 2] * ax - omega[i, 0] * az
        out[i, 9] = velocity[i, 2] + omega[i, 0] * ay - omega[i, 1] * ax
        out[i, 10], out[i, 11], out[i, 12] = omega[i, 0], omega[i, 1], omega[i, 2]
        fx, fy, fz = (mass * (accel[i, 0] + gravity[0]), mass * (accel[i, 1] + gravity[1]),
                      mass * (accel[i, 2] + gravity[2]))
        for j in range(3):
            out[i, 13 + j] = R[0, j] * fx + R[1, j] * fy + R[2, j] * fz
        high = -1e300
        for sx in (-1.0, 1.0):
            for sy in (-1.0, 1.0):
                high = max(high, R[2, 0] * sx * half + R[2, 1] * sy * half + R[2, 2] * top)
        lift[i] = high - top


@numba.njit(cache=True)
def _unpack_state(raw, offset, position, quat, velocity, omega):
    """Rows (position, quaternion x y z w, world linear and angular velocity) -> env-local
    position, (w, x, y, z), velocity, body angular velocity (``_world_to_body``'s formula)."""
    for i in range(raw.shape[0]):
        for j in range(3):
            position[i, j] = raw[i, j] - offset[i, j]
            velocity[i, j] = raw[i, 7 + j]
        ux, uy, uz, w = raw[i, 3], raw[i, 4], raw[i, 5], raw[i, 6]
        quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3] = w, ux, uy, uz
        vx, vy, vz = raw[i, 10], raw[i, 11], raw[i, 12]
        tx, ty, tz = 2 * (vy * uz - vz * uy), 2 * (vz * ux - vx * uz), 2 * (vx * uy - vy * ux)
        omega[i, 0] = vx + w * tx - (uy * tz - uz * ty)
        omega[i, 1] = vy + w * ty - (uz * tx - ux * tz)
        omega[i, 2] = vz + w * tz - (ux * ty - uy * tx)


def _disconnect(pb: ModuleType, client: int) -> None:
    if pb.isConnected(physicsClientId=client):
        pb.disconnect(physicsClientId=client)
