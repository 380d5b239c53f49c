"""The 2D landing evaluation (METHOD.md 8.1), one protocol for every controller and agent.

Per scenario and noise level, ``trials`` landings run side by side: vehicle at
(x0, y0, z_init_eval) with x0, y0 ~ U(-x_max, x_max), level, yaw 0, the relative-yaw set-point
pi/4 reached by the yaw PID (the turn is part of the method, FINDINGS.md), v_z -0.1 m/s. An
episode ends at touchdown, when the vehicle sinks below h_min (missed the platform), leaves
the fly zone, or at t_max. Success iff touchdown with the vehicle centre within half the
platform edge of the platform centre in world x and y. A trained agent flies as
:class:`landing.learning.controller.AgentController`; any controller plugin flies the same trials.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, Callable

import numpy as np

from ..case import Scenario, TrainingCase
from ..errors import ConfigError
from ..learning.reward import End
from ..noise import NoiseLevel, level_noise
from ..noise import result_key as noise_key
from ..noise import selection as noise_selection
from ..noise import spec_of as noise_spec
from ..randomize import RandomizeConfig, Randomizer
from ..types import PlatformGeometry, Setpoints, VehicleParams
from ..vehicle.contact import box_lowest_and_tilt
from ..vehicle.observer import PAPER_NOISE
from ..vehicle.simulated import SimulatedVehicle, VehicleConfig
from ..vehicle.touchdown import Touchdown
from ..deck import floor_drop_m
from .outcomes import TouchdownConfig, judge, record_outcomes, touchdown_summary

__all__ = ["EvalConfig", "evaluate", "NOISE_LEVELS", "trial_seed", "diverged_note"]


# the built-in levels by results key (landing.noise has the levels as data, your own ones too)
NOISE_LEVELS = {"noiseless": {"noise_position_m": 0.0, "noise_velocity_m_s": 0.0}, "noisy": PAPER_NOISE}


MAX_TRIALS = 100_000  # landings per cell (scenario x noise level); the paper flies 150
MAX_BATCH = 10_000  # environments simulated side by side in one evaluation batch


LEVEL_NOISE = {"noiseless": "none", "noisy": "paper"}  # EvalConfig.noise of one built-in level
PARK_AFTER_S = 0.5  # an ended trial's vehicle stays where it ended this long (its contacts register)
APPROACH_TRIALS = 10  # trials per batch whose last APPROACH_S before first contact are kept (the report)
APPROACH_S = 2.0


@dataclass(frozen=True, kw_only=True)
class EvalConfig:
    """Evaluation protocol settings.

    Attributes:
        trials: landings per scenario and noise level (paper: 150).
        batch: environments simulated side by side (<= trials).
        noise: which noise levels to run: "none", "paper", "both", a level of ``noise_levels``
            or a comma-separated list of them (:mod:`landing.noise`).
        noise_levels: your own levels, ``(name, NoiseLevel)`` pairs (``[eval.noise.NAME]``).
        vehicle: timing and low-level stack of the simulated vehicle (noise is set per level).
        randomize: per-trial draws of conditions (``[eval.randomize]``, :mod:`landing.randomize`);
            every draw is recorded under ``randomization`` in the results.
        touchdown: the post-touchdown phase and the ``clean`` limits (``[eval.touchdown]``,
            :class:`landing.evaluation.outcomes.TouchdownConfig`); None: the paper's trial only (what the
            seed validation runs: it selects by success alone).
        workers: processes evaluating cells (scenario x noise level) side by side in
            ``landing run`` / ``landing eval``, and training seeds side by side with per-seed
            batching (``[train] batching``); 1: all in this process. The results do not depend
            on it (:mod:`landing.runs.cells`).
    """

    trials: int = 150
    batch: int = 150
    noise: str = "both"
    noise_levels: tuple[tuple[str, NoiseLevel], ...] = ()
    vehicle: VehicleConfig = field(default_factory=VehicleConfig)
    randomize: RandomizeConfig = field(default_factory=RandomizeConfig)
    touchdown: TouchdownConfig | None = field(default_factory=TouchdownConfig)
    workers: int = 1

    def __post_init__(self) -> None:
        if not (isinstance(self.workers, int) and not isinstance(self.workers, bool) and 1 <= self.workers <= 64):
            raise ConfigError(f"eval: workers = {self.workers!r} must be an integer in [1, 64]")
        if not (isinstance(self.trials, int) and 1 <= self.trials <= MAX_TRIALS):
            raise ConfigError(f"eval: trials = {self.trials!r} must be an integer in 1..{MAX_TRIALS} per scenario and "
                              f"noise level (the paper's 150; more are hours per cell: run several evaluations "
                              f"with different --eval-seed instead)")
        if not (isinstance(self.batch, int) and 1 <= self.batch <= MAX_BATCH):
            raise ConfigError(f"eval: batch = {self.batch!r} must be an integer in 1..{MAX_BATCH}")
        if not all(isinstance(lv, NoiseLevel) for _, lv in self.noise_levels):
            raise ConfigError("eval: noise_levels must be (name, NoiseLevel) pairs ([eval.noise.NAME] tables)")
        noise_selection(self.noise, dict(self.noise_levels), "eval: noise")

    @property
    def levels(self) -> list[str]:
        """The results keys of the levels flown (``noiseless``, ``noisy``, your levels' names)."""
        return [noise_key(n) for n in noise_selection(self.noise, dict(self.noise_levels), "eval: noise")]

    def cell_noise(self, level: str, scenario: Scenario) -> NoiseLevel:
        """The noise the cells of results key ``level`` fly in ``scenario``."""
        return level_noise(noise_spec(level), dict(self.noise_levels), dict(scenario.noise))


def trial_seed(seed: int, scenario: str, level: str, batch_index: int) -> list[int]:
    """Seed sequence of one batch of trials: disjoint streams per purpose and scenario."""
    return [seed, sum(map(ord, scenario)) * 7919 + len(scenario), 0 if level == "noiseless" else 1, batch_index]


def _jitter(history: np.ndarray, duration_s: np.ndarray) -> np.ndarray:
    """Direction changes of the set-point per second: sign flips of its nonzero increments."""
    d = np.diff(history, axis=0)
    out = np.zeros(history.shape[1])
    for j in range(history.shape[1]):
        s = np.sign(d[:, j])
        s = s[s != 0]
        flips = np.count_nonzero(s[1:] != s[:-1]) if len(s) > 1 else 0
        out[j] = flips / duration_s[j] if duration_s[j] > 0 else 0.0
    return out


def _travel(history: np.ndarray, duration_s: np.ndarray) -> np.ndarray:
    """The set-point's travel per second: the sum of its increments' magnitudes over the duration."""
    total = np.abs(np.diff(history, axis=0)).sum(axis=0)
    return np.where(duration_s > 0, total / np.where(duration_s > 0, duration_s, 1.0), 0.0)


def run_trials(make_controller: Callable[[int], Any], make_simulator: Callable[[int], Any],
               make_motion: Callable[[int], Any], case: TrainingCase, vehicle_params: VehicleParams,
               platform: PlatformGeometry, vconfig: VehicleConfig, n: int, seed_seq: list[int],
               record: bool = False, true_vehicle: VehicleParams | None = None,
               randomize: RandomizeConfig | None = None, park_after_s: float | None = PARK_AFTER_S,
               touchdown: TouchdownConfig | None = None, start_height_m: float | None = None) -> dict[str, Any]:
    """Run ``n`` landings side by side; per-trial outcome arrays (and trajectories if ``record``).

    ``vehicle_params`` is the body the flight controller believes, ``true_vehicle`` (default
    the same) the one ``make_simulator`` built. A trial that ended ``park_after_s`` ago (its
    touchdown record and engine contact kept) is lifted to a hover out of reach of the ground
    and the platform while the others fly on: a vehicle left sitting on its platform makes the
    engine solve its contacts every step (None: keep every vehicle where it ended).

    ``touchdown`` (None: the paper's trial only) watches every trial through its first contact:
    a trial that ended at the paper's touchdown goes on for ``post_touchdown_s`` after its first
    contact under the land detector (:mod:`landing.vehicle.contact`), the platform still moving, and is
    parked when that phase ends; its outcomes (``td_*`` keys) and ``clean`` are judged then.
    The paper's ``success`` and figures are latched at its touchdown as before.
    ``start_height_m`` (None: ``case.z_init_eval_m``): the trials' start height (a scenario's).
    """
    controller = make_controller(n)
    sim = make_simulator(n)
    veh = None
    try:
        veh = SimulatedVehicle(sim, make_motion(n), vehicle=vehicle_params, platform=platform,
                               agent_rate_hz=controller.rate_hz, config=vconfig, seed=int(np.random.SeedSequence(
                                   seed_seq).generate_state(1)[0]), true_vehicle=true_vehicle)
        rng = np.random.default_rng(seed_seq)
        x0 = rng.uniform(-case.x_max_m, case.x_max_m, n)
        y0 = rng.uniform(-case.x_max_m, case.x_max_m, n)
        z0 = case.z_init_eval_m if start_height_m is None else start_height_m
        pos = np.stack([x0, y0, np.full(n, z0)], axis=1)
        sp = Setpoints.hold(n, case.v_z_ref_m_s, case.eval_yaw_rel_rad)
        everyone = np.ones(n, dtype=bool)
        draws: dict[str, np.ndarray] = {}
        if randomize is not None and randomize.active:  # a stream of its own: the trials stay the same
            draws = Randomizer(randomize, veh).apply(veh, everyone, np.random.default_rng([*seed_seq, 5]))
        veh.reset(everyone, pos, 0.0, sp)
        if touchdown is not None:
            veh.watch(everyone, touchdown.land_detector())
        controller.reset(everyone)
        for _ in range(veh.settle_intervals):
            veh.advance(sp)
        veh.begin_episode(everyone)
        max_steps = int(controller.rate_hz * case.t_max_eval_s)
        end = np.zeros(n, dtype=np.int64)
        end_time = np.full(n, np.nan)
        end_pos = np.zeros((n, 3))
        end_plat = np.zeros((n, 3))
        history = np.zeros((max_steps + 1, 2, n))
        traj: list[np.ndarray] = []
        traj_t: list[np.ndarray] = []
        traj_q: list[np.ndarray] = []
        traj_sp: list[np.ndarray] = []
        steps = 0
        ended_at = np.full(n, -1)
        parked = np.zeros(n, dtype=bool)
        park_steps = None if (park_after_s is None or record) else max(1, int(round(park_after_s * controller.rate_hz)))
        td = veh.touchdown
        kept = {k: getattr(td, k).copy() for k in ("happened", "time_s", "vehicle_position_m", "platform_position_m",
                                                  "relative_velocity_m_s", "engine_contact", "deck_offset_m",
                                                  "on_tilted_deck")}
        park_pos = np.tile([0.0, 0.0, max(z0, case.z_init_eval_m) + 2.0], (n, 1))
        watching = touchdown is not None
        post_s = touchdown.post_touchdown_s if watching else 0.0
        phase_done = np.zeros(n, dtype=bool)  # the post-touchdown phase is over (or there is none)
        td_out = _empty_touchdown(n) if watching else {}
        rec = veh.contact
        extra_steps = int(np.ceil(post_s * controller.rate_hz)) + 1 if watching else 0
        t_cut = None  # the episode clocks when the paper's trials time out
        k_app = min(n, APPROACH_TRIALS) if watching else 0
        approach: list[np.ndarray] = []  # per agent step: time, height of the lowest corner over the deck, offset

        while (steps < max_steps and (end == End.NONE).any()) or (
                watching and steps < max_steps + extra_steps and (~phase_done).any()):
            sp = controller(veh.observation, sp)
            if parked.any():  # parked vehicles hold a level hover
                sp.pitch_rad[parked], sp.roll_rad[parked], sp.v_z_m_s[parked] = 0.0, 0.0, 0.0
            if steps + 1 <= max_steps:
                history[steps + 1, 0], history[steps + 1, 1] = sp.pitch_rad, sp.roll_rad
            veh.advance(sp)
            steps += 1
            if steps == max_steps:
                t_cut = veh.t_local.copy()
            state, plat = veh.vehicle_state(), veh.platform_state()
            if k_app:
                low, _ = box_lowest_and_tilt(state.position_m[:k_app], state.quaternion_wxyz[:k_app], veh._box_half)
                approach.append(np.stack([veh.t_local[:k_app], low - plat.position_m[:k_app, 2] - platform.top_height_m,
                                          np.linalg.norm(state.position_m[:k_app, :2] - plat.position_m[:k_app, :2],
                                                         axis=1)]))
            if record:
                traj.append(np.concatenate([state.position_m, plat.position_m], axis=1).copy())
                traj_t.append(veh.t_local.copy())
                traj_q.append(state.quaternion_wxyz.copy())
                sp_now = veh.setpoints
                traj_sp.append(np.stack([np.broadcast_to(sp_now.roll_rad, (n,)), np.broadcast_to(sp_now.pitch_rad, (n,)),
                                         np.broadcast_to(sp_now.v_z_m_s, (n,))], axis=1).astype(float))
            pos_now = state.position_m
            live = (end == End.NONE) & (steps <= max_steps)
            drop = floor_drop_m(plat, platform.top_height_m, platform.size_xy_m / 2)  # None: level on the ground
            floor = case.h_min_eval_m if drop is None else case.h_min_eval_m - drop
            reason = np.select(
                [veh.diverged, veh.touchdown.happened, pos_now[:, 2] < floor,
                 (np.abs(pos_now[:, 0]) >= case.x_max_m) | (np.abs(pos_now[:, 1]) >= case.x_max_m)],
                [End.DIVERGED, End.TOUCHDOWN, End.MIN_ALTITUDE, End.FLY_ZONE], End.NONE)
            new = live & (reason != End.NONE)
            end[new] = reason[new]
            end_time[new] = veh.t_local[new]
            end_pos[new] = pos_now[new]
            end_plat[new] = plat.position_m[new]
            ended_at[new] = steps
            if watching:
                # a trial's phase: from its first contact (else its end) for post_touchdown_s; only
                # paper touchdowns have one, every other ending is over at once
                start = np.where(rec.touched, rec.first_time_s, end_time)
                ended = end != End.NONE
                over = ~phase_done & ((ended & ((end != End.TOUCHDOWN) | (veh.t_local >= start + post_s - 1e-9)))
                                      | (~ended & (steps >= max_steps)) | (steps >= max_steps + extra_steps))
                if over.any():
                    _snapshot(td_out, over, end == End.TOUCHDOWN, veh, state, plat, platform, touchdown)
                    phase_done |= over
                    veh.watch(over, None)
            if park_steps is not None:
                due = ~parked & (ended_at >= 0) & (steps - ended_at >= park_steps)
                if watching:
                    due = ~parked & phase_done & ((end == End.TOUCHDOWN) | (steps - ended_at >= park_steps))
                if due.any() and ((end == End.NONE).any() or (watching and (~phase_done).any())):
                    for k, v in kept.items():
                        v[due] = getattr(td, k)[due]
                    veh.reset(due, park_pos, 0.0, Setpoints.hold(n, 0.0, case.eval_yaw_rel_rad))
                    parked |= due
        timeout = end == End.NONE
        end[timeout] = End.TIMEOUT
        end_time[timeout] = (veh.t_local if t_cut is None else t_cut)[timeout]
        for k, v in kept.items():  # the touchdown record: parked trials' as they were parked
            v[~parked] = getattr(td, k)[~parked]
        td = Touchdown(kept["happened"], kept["time_s"], kept["vehicle_position_m"], kept["platform_position_m"],
                       kept["relative_velocity_m_s"], kept["engine_contact"], kept["deck_offset_m"],
                       kept["on_tilted_deck"])
        at_td = end == End.TOUCHDOWN
        err_xy = np.where(at_td[:, None], td.offset_xy_m(), end_pos[:, :2] - end_plat[:, :2])
        success = at_td & (np.abs(err_xy) <= platform.size_xy_m / 2).all(axis=1)
        paper_steps = min(steps, max_steps)  # the post-touchdown phase adds none to the paper's figures
        # a trial's own set-points: up to the interval it ended in (its episode clock also counts the
        # settle time, so its end time in intervals would reach past its end)
        steps_per_trial = np.clip(np.where(ended_at >= 0, ended_at, paper_steps), 1, paper_steps)
        jit, travel = np.zeros(n), np.zeros(n)
        for axis in range(2):
            h = history[: paper_steps + 1, axis]
            masked = np.where(np.arange(paper_steps + 1)[:, None] <= steps_per_trial[None, :], h,
                              h[steps_per_trial, np.arange(n)])
            jit += _jitter(masked, np.nan_to_num(end_time))
            travel += _travel(masked, np.nan_to_num(end_time))
        out = {
            "success": success, "end": end, "touchdown": at_td, "time_s": end_time,
            "touchdown_error_m": np.where(at_td, np.linalg.norm(err_xy, axis=1), np.nan),
            "touchdown_rel_speed_m_s": np.where(at_td, np.linalg.norm(td.relative_velocity_m_s, axis=1), np.nan),
            # the two components of the relative velocity at touchdown (vertical: its magnitude)
            "touchdown_v_vertical_m_s": np.where(at_td, np.abs(td.relative_velocity_m_s[:, 2]), np.nan),
            "touchdown_v_horizontal_m_s": np.where(at_td, np.linalg.norm(td.relative_velocity_m_s[:, :2], axis=1),
                                                   np.nan),
            "engine_contact": td.engine_contact.copy(), "jitter_per_s": jit / 2,
            "setpoint_travel_deg_per_s": np.degrees(travel) / 2, "x0": x0, "y0": y0,
            **{f"rand.{k}": v for k, v in draws.items()},
        }
        if watching:
            out.update(td_out)
            out["td_contact_lag_s"] = np.where(at_td & out["td_engine_first"], out["td_first_time_s"] - td.time_s, np.nan)
            verdict = judge(out, touchdown, float(true_vehicle.mass_kg if true_vehicle else vehicle_params.mass_kg)
                            * vconfig.gravity_m_s2)
            out["clean"] = verdict["clean"]
            for k in ("hard", "fast", "tilted"):
                out["td_" + k] = verdict[k]
            out["td_approach"] = _approach(approach, out["td_first_time_s"][:k_app], n, controller.rate_hz)
        if record:
            out["trajectory"] = np.stack(traj) if traj else np.zeros((0, n, 6))
            out["trajectory_time_s"] = np.stack(traj_t) if traj_t else np.zeros((0, n))
            # the vehicle's attitude and the set-points it flew (roll, pitch in rad; v_z in m/s), per row
            out["trajectory_quaternion_wxyz"] = np.stack(traj_q) if traj_q else np.zeros((0, n, 4))
            out["trajectory_setpoints"] = np.stack(traj_sp) if traj_sp else np.zeros((0, n, 3))
        return out
    finally:
        sim.close()
        if veh is not None:
            veh.fc.close()  # the flight controller's processes (firmware in the loop)


def diverged_note(result: dict[str, Any], who: str) -> str | None:
    """One line naming the cells of an :func:`evaluate` result with diverged trials (the
    physics went NaN or unbounded: scored as failed landings, counted under ``diverged``)."""
    cells = [(name, level, m.get("diverged", 0)) for name, levels in result.get("metrics", {}).items()
             for level, m in levels.items() if isinstance(m, dict) and m.get("diverged")]
    if not cells:
        return None
    total = sum(c[2] for c in cells)
    where = ", ".join(f"{name} {level}: {k}" for name, level, k in cells[:4]) + (", ..." if len(cells) > 4 else "")
    return (f"{who}: {total} of the trials diverged (the simulation went NaN or unbounded; {where}); they count as "
            f"failed landings, under 'diverged' in the metrics")


HEAVE_SAMPLES = 41  # instants from the trial's start to its first contact the deck's mean heave speed is taken at


def _approach(rows: list[np.ndarray], first_s: np.ndarray, n: int, rate_hz: float) -> np.ndarray:
    """(n, 3, T) time before first contact (s, <= 0), lowest corner over the deck (m) and
    horizontal offset (m) over the last APPROACH_S, for the first trials (NaN elsewhere)."""
    width = int(round(APPROACH_S * rate_hz)) + 1
    out = np.full((n, 3, width), np.nan)
    if not rows:
        return out
    hist = np.stack(rows)  # (steps, 3, k)
    for j in range(hist.shape[2]):
        if not np.isfinite(first_s[j]):
            continue
        t = hist[:, 0, j]
        keep = np.flatnonzero((t <= first_s[j] + 1e-9) & (t >= first_s[j] - APPROACH_S - 1e-9))[-width:]
        out[j, 0, :len(keep)] = t[keep] - first_s[j]
        out[j, 1:, :len(keep)] = hist[keep, 1:, j].T
    return out


def touchdown_trials(merged: dict[str, np.ndarray]) -> dict[str, Any]:
    """The per-trial figures the report plots (JSON-ready): offset and relative speed at the
    touchdown, the outcome of each trial, and the approach of the first trials."""
    def fl(x: np.ndarray) -> list[float | None]:
        return [None if not np.isfinite(v) else round(float(v), 4) for v in x]

    outcome = np.full(len(merged["success"]), "clean", dtype=object)
    for key, name in (("td_tilted", "tilted"), ("td_fast", "fast"), ("td_hard", "hard"), ("td_bounced", "bounced"),
                      ("td_slid_off", "slid off"), ("td_tipped", "tipped")):
        outcome[np.asarray(merged[key], bool)] = name
    outcome[~np.asarray(merged["td_on_deck"], bool) & (outcome == "clean")] = "off deck"
    outcome[~np.asarray(merged["success"], bool)] = "failed (paper)"
    speed = np.hypot(merged["td_v_down_m_s"], merged["td_v_horizontal_m_s"])
    app = merged["td_approach"]
    app = app[:, :, ::max(1, (app.shape[2] - 1) // 40)]  # at most ~20 samples per second in the file
    shown = np.flatnonzero(np.isfinite(app[:, 0, :]).any(axis=1))
    return {"offset_m": fl(merged["td_final_offset_m"]), "touchdown_offset_m": fl(merged["touchdown_error_m"]),
            "speed_m_s": fl(speed), "v_down_m_s": fl(merged["td_v_down_m_s"]),
            "v_horizontal_m_s": fl(merged["td_v_horizontal_m_s"]), "outcome": outcome.tolist(),
            "approach": {"trial": shown.tolist(), "t_s": [fl(app[j, 0]) for j in shown],
                         "height_m": [fl(app[j, 1]) for j in shown], "offset_m": [fl(app[j, 2]) for j in shown]}}


def _empty_touchdown(n: int) -> dict[str, np.ndarray]:
    out = {k: np.full(n, np.nan) for k in ("td_first_time_s", "td_v_down_m_s", "td_v_horizontal_m_s", "td_tilt_deg",
                                           "td_peak_force_n", "td_impulse_n_s", "td_final_offset_m", "td_max_tilt_deg",
                                           "td_peak_step_force_n", "td_deck_heave_m_s", "td_deck_heave_mean_m_s")}
    out.update({k: np.zeros(n, dtype=bool) for k in ("td_engine_first", "td_bounced", "td_slid_off", "td_tipped",
                                                     "td_on_deck")})
    return out


def _snapshot(out: dict[str, np.ndarray], rows: np.ndarray, paper_td: np.ndarray, veh: SimulatedVehicle, state: Any,
              plat: Any, platform: PlatformGeometry, config: TouchdownConfig) -> None:
    """The outcomes of ``rows`` at the end of their post-touchdown phase (from the contact record);
    the touchdown figures only for trials that ended at the paper's touchdown."""
    rec = veh.contact
    out["td_engine_first"][rows] = (rec.engine_first & rec.touched)[rows]
    got = record_outcomes(rec, state.position_m, plat.position_m, platform.size_xy_m,
                          config.tip_rad(veh._box_half), rows & paper_td, plat.quaternion_wxyz)
    for k, v in got.items():
        out[k][rows & paper_td] = v[rows & paper_td]
    # the deck's heave at the first contact against its mean over the trial until then: the motion
    # is a function of each environment's clock, so both are read off it exactly
    sel = rows & paper_td & np.isfinite(out["td_first_time_s"])
    if sel.any():
        first = np.where(sel, out["td_first_time_s"], 0.0)
        heave = np.abs(np.stack([np.asarray(veh.motion.state(first * f).velocity_m_s)[:, 2]
                                 for f in np.linspace(0.0, 1.0, HEAVE_SAMPLES)]))  # (samples, n)
        out["td_deck_heave_m_s"][sel] = heave[-1, sel]
        out["td_deck_heave_mean_m_s"][sel] = heave.mean(axis=0)[sel]


def summarize(outcome: dict[str, Any]) -> dict[str, Any]:
    """Means over trials of one scenario and noise level (JSON-ready)."""
    end = outcome["end"]
    td = outcome["touchdown"]

    def mean(x: np.ndarray) -> float | None:
        x = x[np.isfinite(x)]
        return float(x.mean()) if len(x) else None

    def median(key: str) -> float | None:
        x = outcome.get(key)
        if x is None:
            return None
        x = x[np.isfinite(x)]
        return float(np.median(x)) if len(x) else None

    return {
        "success_rate": float(outcome["success"].mean()),
        "touchdown_rate": float(td.mean()),
        "touchdown_error_m": mean(outcome["touchdown_error_m"]),
        "touchdown_rel_speed_m_s": mean(outcome["touchdown_rel_speed_m_s"]),
        "time_to_touchdown_s": mean(np.where(td, outcome["time_s"], np.nan)),
        "fly_zone_exits": int((end == End.FLY_ZONE).sum()),
        "timeouts": int((end == End.TIMEOUT).sum()),
        "missed_platform": int((end == End.MIN_ALTITUDE).sum()),
        "diverged": int((end == End.DIVERGED).sum()),
        "engine_contact_agreement": float((outcome["engine_contact"] == td).mean()),
        "jitter_per_s": mean(outcome["jitter_per_s"]),
        # the amplitude beside the count: degrees the attitude set-point moves per second, per axis
        "setpoint_travel_deg_per_s": mean(outcome["setpoint_travel_deg_per_s"]),
        "median_touchdown_error_m": median("touchdown_error_m"),
        "median_touchdown_v_vertical_m_s": median("touchdown_v_vertical_m_s"),
        "median_touchdown_v_horizontal_m_s": median("touchdown_v_horizontal_m_s"),
        **touchdown_summary(outcome),
    }


def evaluate(make_controller: Callable[..., Any], make_simulator: Callable[[int, VehicleParams], Any],
             make_motion: Callable[[Scenario, int], Any], case: TrainingCase, scenarios: list[Scenario],
             config: EvalConfig, seed: int, vehicle_params: VehicleParams,
             on_batch: Callable[[str, str, int], None] | None = None,
             bodies: Callable[[VehicleConfig], tuple[VehicleParams, VehicleParams]] | None = None) -> dict[str, Any]:
    """Run the protocol over ``scenarios`` and the configured noise levels.

    ``make_controller(n, body)`` builds the controller for n environments of the believed body;
    ``make_simulator(n, body)`` n environments of the physics' body; ``bodies`` maps a
    scenario's vehicle config (the run's, with the scenario's ``[vehicle]`` tables merged) to
    the (believed, true) bodies (default: ``vehicle_params`` for both).

    Returns ``{"success_rate": {scenario: {level: fraction}}, "metrics": {...}, "trials": n,
    "noise": {scenario: {level: the observer noise flown}}, "scenarios": {scenario: definition}}``.
    """
    from ..scenarios import apply_vehicle_tables

    platform = PlatformGeometry(size_xy_m=case.platform_size_m)
    rates: dict[str, dict[str, float]] = {}
    clean: dict[str, dict[str, float]] = {}
    trials_td: dict[str, dict[str, Any]] = {}
    metrics: dict[str, dict[str, Any]] = {}
    randomization: dict[str, dict[str, Any]] = {}
    flown: dict[str, dict[str, dict[str, float]]] = {}
    for scen in scenarios:
        name = scen.name
        base = apply_vehicle_tables(config.vehicle, scen.vehicle, f"scenario '{name}'")
        believed, body = bodies(base) if bodies is not None else (vehicle_params, vehicle_params)
        for level in config.levels:
            noise = config.cell_noise(level, scen).as_dict()
            # [eval.randomize.observer] draws replace the level's value per trial (recorded there)
            flown.setdefault(name, {})[level] = {k: ("drawn per trial: see randomization"
                                                     if k in config.randomize.observer else v)
                                                 for k, v in noise.items()}
            obs = replace(base.observer, **noise)
            vconfig = replace(base, observer=obs)
            outcomes = []
            done = 0
            batch_index = 0
            while done < config.trials:
                n = min(config.batch, config.trials - done)
                outcomes.append(run_trials(lambda m: make_controller(m, believed), lambda m: make_simulator(m, body),
                                           lambda m: make_motion(scen, m), case, believed, platform, vconfig,
                                           n, trial_seed(seed, name, level, batch_index), true_vehicle=body,
                                           randomize=config.randomize, touchdown=config.touchdown,
                                           start_height_m=scen.start_height_m))
                done += n
                batch_index += 1
                if on_batch is not None:
                    on_batch(name, level, n)
            merged = {k: np.concatenate([o[k] for o in outcomes]) for k in outcomes[0]}
            s = summarize(merged)
            rates.setdefault(name, {})[level] = s["success_rate"]
            if "clean_rate" in s:
                clean.setdefault(name, {})[level] = s["clean_rate"]
                trials_td.setdefault(name, {})[level] = touchdown_trials(merged)
            metrics.setdefault(name, {})[level] = s
            drawn = {k[5:]: merged[k].tolist() for k in merged if k.startswith("rand.")}
            if drawn:
                randomization.setdefault(name, {})[level] = {**drawn, "success": merged["success"].tolist()}
    out = {"success_rate": rates, "clean_rate": clean, "metrics": metrics, "trials": config.trials, "noise": flown,
           "scenarios": {s.name: s.to_json() for s in scenarios}}
    if randomization:
        out["randomization"] = randomization
    if trials_td:
        out["touchdowns"] = trials_td
    return out


def paper_table_order(case: TrainingCase) -> list[str]:
    return [s.name for s in case.scenarios]
