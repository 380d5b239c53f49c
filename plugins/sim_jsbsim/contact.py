"""The plugin's own vehicle-platform contact model: JSBSim's ground reactions touch earth-fixed
terrain only, so the moving platform's top pushes on the collision box here and the force
enters JSBSim with the rotor forces.

Penalty contact at the eight corners of the collision box: a corner over the platform square
and below its top (at most the platform's height: inside the box) gets a spring-damper normal
force ``k d - c d'`` (never pulling), the springs tuned as the model's ground feet
(:data:`.model.CONTACT_STIFFNESS_HZ`, :data:`.model.CONTACT_DAMPING_RATIO`, the weight shared by
four corners), and a regularised Coulomb friction ``-mu f_n v_t / max(|v_t|, v_slip)`` against
the corner's velocity relative to the platform, which carries a vehicle resting on a moving
deck. The force is computed from the state at the start of the step and held over it, like
every other external force of this backend. A tilted or rotating deck (``PlatformState``'s
attitude) uses :func:`tilted_platform_contact`: the same model in the deck's frame.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from landing.rotation import rotation_into

__all__ = ["platform_contact", "tilted_platform_contact", "contact_constants", "SLIP_SPEED_M_S"]

# Below this sliding speed friction is viscous (mu f_n / v_slip per m/s): explicit integration
# at the 2 ms step stays stable (0.4 of the limit for the Hummingbird at rest), and a vehicle
# resting on a deck creeps at most ~v_slip * (tangential load / (mu f_n)).
SLIP_SPEED_M_S = 0.05


def contact_constants(mass_kg: float, stiffness_hz: float, damping_ratio: float, corners: int = 4) -> tuple[float, float]:
    """Spring (N/m) and damper (N s/m) of one corner: ``corners`` of them carry the weight at
    ``stiffness_hz`` with ``damping_ratio``."""
    omega = 2 * math.pi * stiffness_hz
    return mass_kg * omega ** 2 / corners, 2 * damping_ratio * mass_kg * omega / corners


@numba.njit(cache=True)
def platform_contact(pos, quat, vel, omega_b, plat_pos, plat_vel, half_edge, top_z, box_half, k, c, mu, v_slip,
                     force_body, torque_body, normal, touching):
    """Contact wrench on each vehicle about its centre of mass, body FLU (N, N m), its total
    normal force (N) and whether any corner touches, for N environments (env-local ENU)."""
    R = np.empty((3, 3))
    for i in range(pos.shape[0]):
        rotation_into(quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3], R)
        wx = R[0, 0] * omega_b[i, 0] + R[0, 1] * omega_b[i, 1] + R[0, 2] * omega_b[i, 2]
        wy = R[1, 0] * omega_b[i, 0] + R[1, 1] * omega_b[i, 1] + R[1, 2] * omega_b[i, 2]
        wz = R[2, 0] * omega_b[i, 0] + R[2, 1] * omega_b[i, 1] + R[2, 2] * omega_b[i, 2]
        fx = fy = fz = tx = ty = tz = 0.0
        fn_sum = 0.0
        hit = False
        top = plat_pos[i, 2] + top_z
        for sx in (-1.0, 1.0):
            for sy in (-1.0, 1.0):
                for sz in (-1.0, 1.0):
                    bx, by, bz = sx * box_half[0], sy * box_half[1], sz * box_half[2]
                    rx = R[0, 0] * bx + R[0, 1] * by + R[0, 2] * bz
                    ry = R[1, 0] * bx + R[1, 1] * by + R[1, 2] * bz
                    rz = R[2, 0] * bx + R[2, 1] * by + R[2, 2] * bz
                    px, py, pz = pos[i, 0] + rx, pos[i, 1] + ry, pos[i, 2] + rz
                    d = top - pz
                    if d <= 0.0 or d > top_z or abs(px - plat_pos[i, 0]) > half_edge \
                            or abs(py - plat_pos[i, 1]) > half_edge:
                        continue
                    hit = True
                    # the corner's velocity relative to the platform
                    vx = vel[i, 0] + wy * rz - wz * ry - plat_vel[i, 0]
                    vy = vel[i, 1] + wz * rx - wx * rz - plat_vel[i, 1]
                    vz = vel[i, 2] + wx * ry - wy * rx - plat_vel[i, 2]
                    fn = k * d - c * vz
                    if fn <= 0.0:
                        continue
                    speed = math.sqrt(vx * vx + vy * vy)
                    scale = -mu * fn / max(speed, v_slip)
                    cx, cy, cz = scale * vx, scale * vy, fn
                    fx += cx
                    fy += cy
                    fz += cz
                    tx += ry * cz - rz * cy
                    ty += rz * cx - rx * cz
                    tz += rx * cy - ry * cx
                    fn_sum += fn
        # world -> body: R^T
        for j in range(3):
            force_body[i, j] = R[0, j] * fx + R[1, j] * fy + R[2, j] * fz
            torque_body[i, j] = R[0, j] * tx + R[1, j] * ty + R[2, j] * tz
        normal[i] = fn_sum
        touching[i] = hit


@numba.njit(cache=True)
def tilted_platform_contact(pos, quat, vel, omega_b, plat_pos, plat_vel, plat_quat, plat_omega, half_edge, top_z,
                            box_half, k, c, mu, v_slip, force_body, torque_body, normal, touching):
    """:func:`platform_contact` against a tilted, rotating deck: the corners in the deck's frame
    (origin at the platform origin, rotation ``plat_quat``, w first), the penetration ``d``
    along the deck's normal, the spring-damper along that normal against the corner's velocity
    relative to the deck's material point under it (``v_o + omega x r``, ``plat_omega`` world
    frame), the friction in the deck's plane. For a level deck the numbers equal
    :func:`platform_contact`'s to rounding (the simulator calls that one then)."""
    R = np.empty((3, 3))
    D = np.empty((3, 3))
    for i in range(pos.shape[0]):
        rotation_into(quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3], R)
        rotation_into(plat_quat[i, 0], plat_quat[i, 1], plat_quat[i, 2], plat_quat[i, 3], D)
        wx = R[0, 0] * omega_b[i, 0] + R[0, 1] * omega_b[i, 1] + R[0, 2] * omega_b[i, 2]
        wy = R[1, 0] * omega_b[i, 0] + R[1, 1] * omega_b[i, 1] + R[1, 2] * omega_b[i, 2]
        wz = R[2, 0] * omega_b[i, 0] + R[2, 1] * omega_b[i, 1] + R[2, 2] * omega_b[i, 2]
        ox, oy, oz = plat_omega[i, 0], plat_omega[i, 1], plat_omega[i, 2]
        nx, ny, nz = D[0, 2], D[1, 2], D[2, 2]  # the deck's normal, world frame
        fx = fy = fz = tx = ty = tz = 0.0
        fn_sum = 0.0
        hit = False
        for sx in (-1.0, 1.0):
            for sy in (-1.0, 1.0):
                for sz in (-1.0, 1.0):
                    bx, by, bz = sx * box_half[0], sy * box_half[1], sz * box_half[2]
                    rx = R[0, 0] * bx + R[0, 1] * by + R[0, 2] * bz
                    ry = R[1, 0] * bx + R[1, 1] * by + R[1, 2] * bz
                    rz = R[2, 0] * bx + R[2, 1] * by + R[2, 2] * bz
                    px, py, pz = pos[i, 0] + rx, pos[i, 1] + ry, pos[i, 2] + rz
                    # the corner relative to the platform origin, in the deck frame: D^T (p - o)
                    ex, ey, ez = px - plat_pos[i, 0], py - plat_pos[i, 1], pz - plat_pos[i, 2]
                    lx = D[0, 0] * ex + D[1, 0] * ey + D[2, 0] * ez
                    ly = D[0, 1] * ex + D[1, 1] * ey + D[2, 1] * ez
                    lz = D[0, 2] * ex + D[1, 2] * ey + D[2, 2] * ez
                    d = top_z - lz
                    if d <= 0.0 or d > top_z or abs(lx) > half_edge or abs(ly) > half_edge:
                        continue
                    hit = True
                    # the corner's velocity relative to the deck's material point there
                    vx = vel[i, 0] + wy * rz - wz * ry - (plat_vel[i, 0] + oy * ez - oz * ey)
                    vy = vel[i, 1] + wz * rx - wx * rz - (plat_vel[i, 1] + oz * ex - ox * ez)
                    vz = vel[i, 2] + wx * ry - wy * rx - (plat_vel[i, 2] + ox * ey - oy * ex)
                    vn = vx * nx + vy * ny + vz * nz
                    fn = k * d - c * vn
                    if fn <= 0.0:
                        continue
                    ux, uy, uz = vx - vn * nx, vy - vn * ny, vz - vn * nz  # sliding, in the deck's plane
                    speed = math.sqrt(ux * ux + uy * uy + uz * uz)
                    scale = -mu * fn / max(speed, v_slip)
                    cx, cy, cz = fn * nx + scale * ux, fn * ny + scale * uy, fn * nz + scale * uz
                    fx += cx
                    fy += cy
                    fz += cz
                    tx += ry * cz - rz * cy
                    ty += rz * cx - rx * cz
                    tz += rx * cy - ry * cx
                    fn_sum += fn
        for j in range(3):
            force_body[i, j] = R[0, j] * fx + R[1, j] * fy + R[2, j] * fz
            torque_body[i, j] = R[0, j] * tx + R[1, j] * ty + R[2, j] * tz
        normal[i] = fn_sum
        touching[i] = hit
