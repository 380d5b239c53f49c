"""The touchdown test (METHOD.md A13), identical for every simulator.

A point of the vehicle's collision geometry (a corner of the body box, or the lowest rim point
of a rotor disc, so a tilted vehicle counts too) reaches the platform top while it lies over
the platform square. :class:`Touchdown` latches the state of that sensing tick per environment
(for the success test and the metrics); :func:`touchdown_test` applies the test to any states,
simulated or measured (the deploy loop uses it on a real vehicle's)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from ..deck import vehicle_in_deck_frame
from ..rotation import rotation_into
from ..types import PlatformGeometry, PlatformState, VehicleParams, VehicleState

__all__ = ["Touchdown", "touchdown_test"]


@dataclass
class Touchdown:
    """Latched at the first sensing tick of touchdown, per environment (N,)."""

    happened: np.ndarray
    time_s: np.ndarray
    vehicle_position_m: np.ndarray
    platform_position_m: np.ndarray
    relative_velocity_m_s: np.ndarray
    engine_contact: np.ndarray  # the simulator reported a contact at some tick of the episode
    # a touchdown on a tilted deck: the vehicle centre's offset from the deck centre in the deck's
    # plane (N, 2), and which rows it holds (N,) (None: no such record kept)
    deck_offset_m: np.ndarray | None = None
    on_tilted_deck: np.ndarray | None = None

    def offset_xy_m(self) -> np.ndarray:
        """(N, 2) the vehicle centre's offset from the platform centre at touchdown: in the
        deck's plane for a touchdown on a tilted deck, else in the world's x and y."""
        world = self.vehicle_position_m[:, :2] - self.platform_position_m[:, :2]
        if self.on_tilted_deck is None or not self.on_tilted_deck.any():
            return world
        return np.where(self.on_tilted_deck[:, None], self.deck_offset_m, world)


@numba.njit(cache=True)
def _touchdown_kernel(veh_pos, veh_quat, plat_pos, half_edge, top_z, tol, box_half, rotor_pos, rotor_r):
    """True where a point of the vehicle's collision geometry (the 8 box corners, the lowest
    rim point of each rotor disc) lies over the platform square at or below its top (+ tol)."""
    n = veh_pos.shape[0]
    out = np.zeros(n, dtype=np.bool_)
    R = np.empty((3, 3))
    for i in range(n):
        w, x, y, z = veh_quat[i, 0], veh_quat[i, 1], veh_quat[i, 2], veh_quat[i, 3]
        rotation_into(w, x, y, z, R)
        limit = plat_pos[i, 2] + top_z + tol
        hit = False
        for sx in (-1.0, 1.0):
            for sy in (-1.0, 1.0):
                for sz in (-1.0, 1.0):
                    bx, by, bz = sx * box_half[0], sy * box_half[1], sz * box_half[2]
                    pz = veh_pos[i, 2] + R[2, 0] * bx + R[2, 1] * by + R[2, 2] * bz
                    if pz > limit:
                        continue
                    px = veh_pos[i, 0] + R[0, 0] * bx + R[0, 1] * by + R[0, 2] * bz - plat_pos[i, 0]
                    py = veh_pos[i, 1] + R[1, 0] * bx + R[1, 1] * by + R[1, 2] * bz - plat_pos[i, 1]
                    if abs(px) <= half_edge and abs(py) <= half_edge:
                        hit = True
        if not hit:
            # lowest rim point of a disc with normal n = R e_z: centre - r (e_z - n_z n) / |e_z - n_z n|
            nx, ny, nz = R[0, 2], R[1, 2], R[2, 2]
            dx, dy, dz = -nz * nx, -nz * ny, 1.0 - nz * nz
            norm = math.sqrt(dx * dx + dy * dy + dz * dz)
            for r in range(rotor_pos.shape[0]):
                cx = veh_pos[i, 0] + R[0, 0] * rotor_pos[r, 0] + R[0, 1] * rotor_pos[r, 1] + R[0, 2] * rotor_pos[r, 2]
                cy = veh_pos[i, 1] + R[1, 0] * rotor_pos[r, 0] + R[1, 1] * rotor_pos[r, 1] + R[1, 2] * rotor_pos[r, 2]
                cz = veh_pos[i, 2] + R[2, 0] * rotor_pos[r, 0] + R[2, 1] * rotor_pos[r, 1] + R[2, 2] * rotor_pos[r, 2]
                if norm > 1e-9:
                    lx, ly, lz = cx - rotor_r * dx / norm, cy - rotor_r * dy / norm, cz - rotor_r * dz / norm
                else:
                    lx, ly, lz = cx, cy, cz
                if lz <= limit and abs(lx - plat_pos[i, 0]) <= half_edge and abs(ly - plat_pos[i, 1]) <= half_edge:
                    hit = True
                    break
        out[i] = hit
    return out


def touchdown_test(vehicle: VehicleState, platform: PlatformState, params: VehicleParams,
                   geometry: PlatformGeometry, tolerance_m: float = 0.005) -> np.ndarray:
    """(N,) bool: the touchdown test on any states (simulated or measured): a point of the
    collision geometry (box corner or lowest rotor-rim point) at or below the platform top
    (+ tolerance) while over the platform square.

    A tilted deck (``platform`` with an attitude): the same test in the deck's frame (heights
    along its normal, the square in its plane); a level deck: the world-frame test, as before."""
    if not platform.level:
        pos_d, quat_d, _ = vehicle_in_deck_frame(platform, vehicle.position_m, vehicle.quaternion_wxyz,
                                                 vehicle.velocity_m_s, geometry.top_height_m, geometry.size_xy_m / 2)
        vehicle = VehicleState(pos_d, quat_d, vehicle.velocity_m_s, vehicle.angular_velocity_rad_s)
        platform = PlatformState(np.zeros_like(pos_d), np.zeros_like(pos_d), np.zeros_like(pos_d))
    return _touchdown_kernel(np.ascontiguousarray(vehicle.position_m, dtype=float),
                             np.ascontiguousarray(vehicle.quaternion_wxyz, dtype=float),
                             np.ascontiguousarray(platform.position_m, dtype=float), geometry.size_xy_m / 2,
                             geometry.top_height_m, float(tolerance_m),
                             np.asarray(params.collision_box_m, dtype=float) / 2, params.rotor_positions_body_m,
                             params.rotor_radius_m)
