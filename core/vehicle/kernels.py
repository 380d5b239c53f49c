"""The compiled kernels of the fused loop (:mod:`.fastpath`): the touchdown test on one row,
a sensing tick (relative state, observer fast path, v_z and yaw PIDs, touchdown, engine
contacts), the sensing sample of a generic tick, the whole agent interval of physics steps and
sensing ticks, and the out-of-reach test of the contact skip. They call the same kernels as the
generic path (attitude controller and motor model, observer filter, PID, disturbance), so the
two paths give the same trajectories bit for bit."""

from __future__ import annotations

import math

import numba
import numpy as np

from ..deck import pose_deck_geoms
from ..rotation import rotation_into
from .disturbance import _add_disturbance_kernel
from .flight import _attitude_motor_kernel
from .observer import _filter_kernel, _relative_kernel
from .pid import _pid_kernel

__all__ = ["touchdown_row"]


@numba.njit(cache=True)
def touchdown_row(px0, py0, pz0, w, x, y, z, plat_pos, half_edge, top_z, tol, box_half, rotor_pos, rotor_r,
                  R):
    """True if a point of one vehicle's collision geometry (the 8 box corners, the lowest rim
    point of each rotor disc) lies over the platform square at or below its top (+ tol).
    ``plat_pos`` is the platform row (3,), ``R`` a (3, 3) scratch matrix."""
    rotation_into(w, x, y, z, R)
    limit = plat_pos[2] + top_z + tol
    for sx in (-1.0, 1.0):
        for sy in (-1.0, 1.0):
            for sz in (-1.0, 1.0):
                bx, by, bz = sx * box_half[0], sy * box_half[1], sz * box_half[2]
                pz = pz0 + R[2, 0] * bx + R[2, 1] * by + R[2, 2] * bz
                if pz > limit:
                    continue
                px = px0 + R[0, 0] * bx + R[0, 1] * by + R[0, 2] * bz - plat_pos[0]
                py = py0 + R[1, 0] * bx + R[1, 1] * by + R[1, 2] * bz - plat_pos[1]
                if abs(px) <= half_edge and abs(py) <= half_edge:
                    return True
    # lowest rim point of a disc with normal n = R e_z: centre - r (e_z - n_z n) / |e_z - n_z n|
    nx, ny, nz = R[0, 2], R[1, 2], R[2, 2]
    dx, dy, dz = -nz * nx, -nz * ny, 1.0 - nz * nz
    norm = math.sqrt(dx * dx + dy * dy + dz * dz)
    for r in range(rotor_pos.shape[0]):
        cx = px0 + R[0, 0] * rotor_pos[r, 0] + R[0, 1] * rotor_pos[r, 1] + R[0, 2] * rotor_pos[r, 2]
        cy = py0 + R[1, 0] * rotor_pos[r, 0] + R[1, 1] * rotor_pos[r, 1] + R[1, 2] * rotor_pos[r, 2]
        cz = pz0 + R[2, 0] * rotor_pos[r, 0] + R[2, 1] * rotor_pos[r, 1] + R[2, 2] * rotor_pos[r, 2]
        if norm > 1e-9:
            lx, ly, lz = cx - rotor_r * dx / norm, cy - rotor_r * dy / norm, cz - rotor_r * dz / norm
        else:
            lx, ly, lz = cx, cy, cz
        if lz <= limit and abs(lx - plat_pos[0]) <= half_edge and abs(ly - plat_pos[1]) <= half_edge:
            return True
    return False


@numba.njit(cache=True)
def _tick(t_row, veh_pos, quat, pp, rel_p, rel_v, rel_yaw, contact_now, contacts_all, lt_p, lt_v, lt_a, lt_yaw,
          lt_t, obs_t, all_valid, prev_v, prev_t, accel, zero_next, samples_taken, fc_i, fc_f, sp, cmd, vz_state,
          vz_kp, vz_ki, vz_kd, vz_windup, vz_lower, vz_upper, yaw_state, yaw_kp, yaw_ki, yaw_kd, yaw_windup,
          yaw_lower, yaw_upper, pid_out, td_happened, td_time, td_veh_pos, td_plat_pos, td_rel_v, td_contact, td_f,
          box_half, td_rotor_pos, rotor_r, R, delayed, ring_p, ring_v, ring_a, ring_yaw, ring_t, ring_valid, ring_i,
          delay, max_delay):
    """A sensing tick after the relative state (finite) is in rel_p, rel_v, rel_yaw: observer
    sample (no noise, drops or decimation; with ``delayed``, through the observer's delay line
    ``ring_*``, as :meth:`landing.vehicle.observer.Observer.sample` does), v_z and yaw PIDs, direct
    overrides, engine contacts (``contact_now``: every row valid if ``contacts_all``, else the
    low rows), touchdown test."""
    n = veh_pos.shape[0]
    if delayed:
        cap = ring_p.shape[0]
        h = (ring_i[0] + 1) % cap
        for i in range(n):
            for j in range(3):
                ring_p[h, i, j] = rel_p[i, j]
                ring_v[h, i, j] = rel_v[i, j]
            ring_t[h, i] = t_row[i]
        _filter_kernel(ring_v[h], all_valid, ring_t[h], prev_v, prev_t, accel, zero_next, fc_f[1])
        for i in range(n):
            for j in range(3):
                ring_a[h, i, j] = accel[i, j]
            ring_yaw[h, i] = rel_yaw[i]
            ring_valid[h, i] = True
            samples_taken[i] += 1
        count = min(ring_i[1] + 1, max_delay + 1)
        ring_i[0], ring_i[1] = h, count
        for i in range(n):
            d = delay[i]
            if count <= d:
                continue  # nothing old enough yet: the previous observation stands
            k = (h - d) % cap
            if not (ring_valid[k, i] and np.isfinite(ring_t[k, i])):
                continue
            for j in range(3):
                lt_p[i, j] = ring_p[k, i, j]
                lt_v[i, j] = ring_v[k, i, j]
                lt_a[i, j] = ring_a[k, i, j]
            lt_yaw[i] = ring_yaw[k, i]
            lt_t[i] = ring_t[k, i]
    else:  # no delay either: the filter writes straight into `latest`
        for i in range(n):
            obs_t[i] = t_row[i]
            for j in range(3):
                lt_p[i, j] = rel_p[i, j]
                lt_v[i, j] = rel_v[i, j]
        _filter_kernel(lt_v, all_valid, obs_t, prev_v, prev_t, accel, zero_next, fc_f[1])
        for i in range(n):
            for j in range(3):
                lt_a[i, j] = accel[i, j]
            lt_yaw[i] = rel_yaw[i]
            lt_t[i] = obs_t[i]
            samples_taken[i] += 1
    fc_i[2] = 1  # the newest tick's relative state is in rel_p, rel_v, rel_yaw
    # v_z and yaw PIDs, then the direct overrides
    for i in range(n):
        obs_t[i] = sp[i, 0] - (-rel_v[i, 2])
    _pid_kernel(vz_state, obs_t, fc_f[0], vz_kp, vz_ki, vz_kd, vz_windup, vz_lower, vz_upper, pid_out)
    for i in range(n):
        cmd[i, 3] = pid_out[i]
        obs_t[i] = sp[i, 1] - rel_yaw[i]
    _pid_kernel(yaw_state, obs_t, fc_f[0], yaw_kp, yaw_ki, yaw_kd, yaw_windup, yaw_lower, yaw_upper,
                pid_out)
    for i in range(n):
        cmd[i, 2] = pid_out[i]
        if np.isfinite(sp[i, 2]):
            cmd[i, 3] = sp[i, 2]
        if np.isfinite(sp[i, 3]):
            cmd[i, 2] = sp[i, 3]
    # touchdown test (engine contact, then the geometric test behind the cheap pre-filter)
    for i in range(n):
        low = veh_pos[i, 2] - td_f[3] <= pp[i, 2] + td_f[1] + td_f[2]
        if contact_now[i] and (contacts_all or low):
            td_contact[i] = True
        if low and not td_happened[i]:
            if touchdown_row(veh_pos[i, 0], veh_pos[i, 1], veh_pos[i, 2], quat[i, 0], quat[i, 1],
                             quat[i, 2], quat[i, 3], pp[i], td_f[0], td_f[1], td_f[2], box_half,
                             td_rotor_pos, rotor_r, R):
                td_happened[i] = True
                td_time[i] = t_row[i]
                for j in range(3):
                    td_veh_pos[i, j] = veh_pos[i, j]
                    td_plat_pos[i, j] = pp[i, j]
                    td_rel_v[i, j] = rel_v[i, j]


@numba.njit(cache=True)
def _sense_kernel(t_row, veh_pos, quat, vel, pp, pv, rel_p, rel_v, rel_yaw, contact_now, lt_p, lt_v, lt_a, lt_yaw,
                  lt_t, obs_t, all_valid, prev_v, prev_t, accel, zero_next, samples_taken, fc_i, fc_f, sp, cmd,
                  vz_state, vz_kp, vz_ki, vz_kd, vz_windup, vz_lower, vz_upper, yaw_state, yaw_kp, yaw_ki, yaw_kd,
                  yaw_windup, yaw_lower, yaw_upper, pid_out, td_happened, td_time, td_veh_pos, td_plat_pos,
                  td_rel_v, td_contact, td_f, box_half, td_rotor_pos, rotor_r, delayed, ring_p, ring_v, ring_a,
                  ring_yaw, ring_t, ring_valid, ring_i, delay, max_delay):
    """The generic loop's sensing tick in one call; False (nothing changed) if the relative
    state is not finite (the caller's divergence handling takes the tick)."""
    _relative_kernel(veh_pos, quat, vel, pp, pv, rel_p, rel_v, rel_yaw)
    s = 0.0
    for i in range(veh_pos.shape[0]):
        s += rel_p[i, 0] + rel_p[i, 1] + rel_p[i, 2] + rel_v[i, 0] + rel_v[i, 1] + rel_v[i, 2]
    if not np.isfinite(s):
        return False
    R = np.empty((3, 3))
    _tick(t_row, veh_pos, quat, pp, rel_p, rel_v, rel_yaw, contact_now, True, lt_p, lt_v, lt_a, lt_yaw, lt_t, obs_t,
          all_valid, prev_v, prev_t, accel, zero_next, samples_taken, fc_i, fc_f, sp, cmd, vz_state, vz_kp, vz_ki,
          vz_kd, vz_windup, vz_lower, vz_upper, yaw_state, yaw_kp, yaw_ki, yaw_kd, yaw_windup, yaw_lower, yaw_upper,
          pid_out, td_happened, td_time, td_veh_pos, td_plat_pos, td_rel_v, td_contact, td_f, box_half,
          td_rotor_pos, rotor_r, R, delayed, ring_p, ring_v, ring_a, ring_yaw, ring_t, ring_valid, ring_i, delay,
          max_delay)
    return True


@numba.njit(cache=True)
def _interval_kernel(step1, step2, mptr, dptr, k_start, n_phys, phase, k_sense, skip_first_sense, sense_here,
                     contacts_ready, qpos, qvel, plat_q, plat_qd, wrench, offsets, contact_now,
                     plat_pos_k, plat_vel_k, times,
                     fc_i, fc_f, cmd, rotor_speed, speed_cmd, params, gains, acc_to_speed2, directions,
                     rotor_pos,
                     fc_out, sp, vz_state, vz_kp, vz_ki, vz_kd, vz_windup, vz_lower, vz_upper,
                     yaw_state, yaw_kp, yaw_ki, yaw_kd, yaw_windup, yaw_lower, yaw_upper, pid_out,
                     veh_pos, rel_p, rel_v, rel_yaw, lt_p, lt_v, lt_a, lt_yaw, lt_t, obs_t, all_valid, prev_v,
                     prev_t, accel, zero_next, samples_taken,
                     td_happened, td_time, td_veh_pos, td_plat_pos, td_rel_v, td_contact, td_f, box_half,
                     td_rotor_pos, rotor_r,
                     disturbed, wind_before, wind_after, wind_ticked, air, drag_c, f_ext, tau_ext, mean_r,
                     w_rotor_f, w_rotor_t, w_f_body, w_t_body, w_f_world, w_t_world, quat_c, omega_c, vel_c,
                     delayed, ring_p, ring_v, ring_a, ring_yaw, ring_t, ring_valid, ring_i, delay, max_delay,
                     watched, has_force, force_n, peak_n, impulse_n_s, dt_s, first_t, window_s, integral_n_s,
                     tilted, deck_q_k, deck_w_k, deck_rows, geom_quat, geom_pos, site_quat, site_pos, deck_geoms,
                     deck_sites, deck_centre):
    """Physics steps ``k_start .. n_phys - 1`` of one interval with their sensing ticks.

    Returns the step index k at which Python must take over the sensing tick (a tick with
    ``sense_here`` False, or a non-finite relative state), ``-(k + 1)`` when the tick at k
    needs the engine's contacts in ``contact_now`` (then call again from k with
    ``contacts_ready``), or ``n_phys`` when done; ``phase`` is that of step ``k_start``.
    fc_i: step counter, attitude decimation, newest tick sensed here. fc_f: pid dt, filter cutoff.
    sp columns: v_z ref, yaw ref, thrust override (NaN: none), yaw-rate override.
    td_f: platform half edge, top height, tolerance, reach.
    ``disturbed``: a gust-free wind, body drag or external force/torque acts; the rotors see the
    air-relative velocity (wind ``wind_before`` until this interval's first sensing tick, when the
    generic loop steps the wind, ``wind_after`` from then on; ``wind_ticked[0]`` records it) and
    the disturbance is folded into every form of the wrench (``w_*``, views of ``fc_out``) by the
    generic path's own kernel.
    ``tilted``: the decks have an attitude (``deck_q_k``, ``deck_w_k``: (n_phys + 1, N, 4 / 3)
    rows); every step poses the engine's platform geoms with it (:func:`landing.deck.pose_deck_geoms`,
    the same as the simulator's own step), and Python takes every sensing tick (``sense_here``
    is False then: the compiled tick is the level deck's).
    ``watched`` rows (the contact record, :mod:`landing.vehicle.contact`) return for their engine contacts
    at every low tick, first contact or not; with ``has_force`` the engine's normal force
    ``force_n`` of every step goes into their ``peak_n``, ``integral_n_s`` and, until ``window_s`` after their
    first contact ``first_t``, ``impulse_n_s`` (as :meth:`landing.vehicle.contact.ContactRecord.add_forces`).
    """
    n = qpos.shape[0]
    o = fc_out.shape[1] - 6
    R = np.empty((3, 3))
    for k in range(k_start, n_phys):
        if phase == 0:
            wind_ticked[0] = 1
        if phase == 0 and not (skip_first_sense and k == k_start):
            if not sense_here:
                return k
            pp = plat_pos_k[k]
            for i in range(n):
                for j in range(3):
                    veh_pos[i, j] = qpos[i, j] - offsets[i, j]
            for i in range(n):
                for j in range(4):
                    quat_c[i, j] = qpos[i, 3 + j]
                for j in range(3):
                    vel_c[i, j] = qvel[i, j]
            _relative_kernel(veh_pos, quat_c, vel_c, pp, plat_vel_k[k], rel_p, rel_v, rel_yaw)
            s = 0.0
            for i in range(n):
                s += rel_p[i, 0] + rel_p[i, 1] + rel_p[i, 2] + rel_v[i, 0] + rel_v[i, 1] + rel_v[i, 2]
            if not np.isfinite(s):
                return k
            if not (contacts_ready and k == k_start):
                for i in range(n):
                    low = veh_pos[i, 2] - td_f[3] <= pp[i, 2] + td_f[1] + td_f[2]
                    if low and (watched[i] or not td_contact[i]):
                        return -(k + 1)
            _tick(times[k], veh_pos, qpos[:, 3:7], pp, rel_p, rel_v, rel_yaw, contact_now, False, lt_p, lt_v, lt_a,
                  lt_yaw, lt_t, obs_t, all_valid, prev_v, prev_t, accel, zero_next, samples_taken, fc_i, fc_f, sp,
                  cmd, vz_state, vz_kp, vz_ki, vz_kd, vz_windup, vz_lower, vz_upper, yaw_state, yaw_kp, yaw_ki,
                  yaw_kd, yaw_windup, yaw_lower, yaw_upper, pid_out, td_happened, td_time, td_veh_pos,
                  td_plat_pos, td_rel_v, td_contact, td_f, box_half, td_rotor_pos, rotor_r, R, delayed, ring_p,
                  ring_v, ring_a, ring_yaw, ring_t, ring_valid, ring_i, delay, max_delay)
        phase += 1
        if phase == k_sense:
            phase = 0
        # one physics step: attitude control + motors, platform rows, the engine's two phases
        run_att = (fc_i[0] % fc_i[1]) == 0
        fc_i[0] += 1
        # the engine's state into C buffers: every kernel below then has the one signature the
        # generic loop's (copied) state arrays give it, so a run compiles each once
        wind = wind_after if wind_ticked[0] else wind_before
        for i in range(n):
            for j in range(4):
                quat_c[i, j] = qpos[i, 3 + j]
            for j in range(3):
                omega_c[i, j] = qvel[i, 3 + j]
                air[i, j] = qvel[i, j] - wind[i, j] if disturbed else qvel[i, j]
        _attitude_motor_kernel(quat_c, omega_c, air, cmd, rotor_speed, speed_cmd, run_att,
                               params, gains, acc_to_speed2, directions, rotor_pos, fc_out)
        if disturbed:
            _add_disturbance_kernel(quat_c, air, drag_c, f_ext, tau_ext, mean_r, w_rotor_f, w_rotor_t,
                                    w_f_body, w_t_body, w_f_world, w_t_world)
        for i in range(n):
            for j in range(3):
                plat_q[i, j] = plat_pos_k[k, i, j]
                plat_qd[i, j] = plat_vel_k[k, i, j]
        if tilted:
            for i in range(n):
                for j in range(3):
                    veh_pos[i, j] = qpos[i, j] - offsets[i, j]
            pose_deck_geoms(deck_rows, deck_q_k[k], deck_w_k[k], plat_pos_k[k], plat_vel_k[k], veh_pos, geom_quat,
                            geom_pos, site_quat, site_pos, deck_geoms, deck_sites, deck_centre, td_f[1], td_f[0],
                            plat_qd)
        step1(mptr, dptr)
        for i in range(n):
            for j in range(6):
                wrench[i, j] = fc_out[i, o + j]
        step2(mptr, dptr)
        if has_force:
            for i in range(n):
                if watched[i]:
                    f = force_n[i]
                    if f > peak_n[i]:
                        peak_n[i] = f
                    integral_n_s[i] += f * dt_s
                    if not (times[k, i] - first_t[i] > window_s):  # NaN: no contact yet
                        impulse_n_s[i] += f * dt_s
    return n_phys


@numba.njit(cache=True)
def _out_of_reach(qpos, qvel, offsets, plat_pos_k, top_z, reach, duration_s, fall_m_s2, margin):
    """True when no vehicle can touch its platform or the ground in the next ``duration_s``:
    its lowest point (``reach`` below its centre) stays above the highest platform top of the
    interval (``plat_pos_k`` rows) and the ground by ``margin``, falling at its current speed
    and accelerating downward at ``fall_m_s2`` throughout (a bound, not a prediction)."""
    drop_a = 0.5 * fall_m_s2 * duration_s * duration_s
    for i in range(qpos.shape[0]):
        high = 0.0
        for k in range(plat_pos_k.shape[0]):
            high = max(high, plat_pos_k[k, i, 2] + top_z)
        vz = qvel[i, 2]
        drop = (-vz if vz < 0.0 else 0.0) * duration_s + drop_a
        if not (qpos[i, 2] - offsets[i, 2] - reach - drop - margin > high):  # NaN: not out of reach
            return False
    return True
