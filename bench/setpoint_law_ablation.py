"""Touchdown quality of one trained agent under variants of the set-point law, same trials.

    python bench/setpoint_law_ablation.py RUN_DIR [--seed S] --variants paper,mean2,flare,...
        [--scenarios static,rpm0.8,rpm1.6] [--trials 30] [--levels noiseless,noisy] [--out F.json]

Every variant flies the run's agent (default: its ensemble) on the final evaluation's trial
draws of each cell (the run's seed + 20011, batch 0), so the variants differ by the law alone.
Variants (docs/METHOD_VERTICAL.md has the chosen one):

* ``paper``: the grid values as chosen, v_z -0.1 m/s (``--method paper``'s law).
* ``meanK``: the mean of the last K attitude set-points (K = 2: the robust default).
* ``flare``: the robust law (mean of 2 and the flare); ``flare-fast``: the flare with a 0.15 m/s
  descent above it (the approach in ~14 s instead of the paper's 21 s).
* ``dwellD``: a set-point reversal is held back until D agent steps after the last change.
* ``zoomZ``: in the final goal cell, the final step's table on observations scaled by
  sigma^-2 (position) and sigma^-1 (velocity), Z times: virtual finer steps by self-similarity.
* the level-off and the landing gate of docs/METHOD_VERTICAL.md (``SetpointLaw.derived``), on
  the paper's attitude law (K = 1; suffix ``-m2``: with the mean of two): ``level`` /
  ``levelT`` (the tilt set-point scaled to at most 14 / T deg below 0.2 m), ``level14-hH`` (below
  H cm), ``level14-fH`` (below H cm of the filtered height, gain 0.1), ``ilevel`` /
  ``ilevel14`` (the agent's indices held instead of the set-point scaled), ``-flare``: with the
  flare; ``gate-fast`` (the gate alone, the approach to the gate height in 14 s),
  ``l10gate`` (level-off below 0.1 m and the gate, the paper's descent time), ``l10gate-fast``
  (approach in 14 s), ``l10gate-fast-lpT`` (the settled test through a T/100 s low-pass),
  ``lgate-flare-fast`` (level-off below 0.2 m, flare, gate, 14 s approach).
* ``capH-vK`` (``-m2``: with the mean of two): the capture of docs/METHOD_VERTICAL.md section 7
  below H cm (20, 40, 60) with k_v = K deg per m/s (8: the PI's, 12, 16), k_p 3 /s, tilt <= 14 deg.
* ``gate``: the robust law, and below 0.1 m above the touchdown height the descent stops while
  the observed horizontal relative speed exceeds 0.1 m/s (a hover-and-gate; the descent above
  the flare at 0.15 m/s so there is time to wait; no gating after 21 s).

Prints, per variant and cell: success, median vertical and horizontal relative speed at
the paper's touchdown, p95 of the horizontal one, median offset, mean jitter, median time to
touchdown; then, from the post-touchdown phase (TouchdownConfig defaults): clean rate, median
and p95 horizontal speed and tilt at the engine's first contact, the shares over the tilt
(15 deg) and horizontal-speed (0.5 m/s) limits.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np
from landing import runs as runlib
from landing.evaluation.outcomes import TouchdownConfig
from landing.evaluation.trials import NOISE_LEVELS, run_trials, trial_seed
from landing.learning.controller import AgentController
from landing.learning.descent import PAPER_LAW, SetpointLaw
from landing.learning.methods import Method, setpoint_law
from landing.registry import build_registry
from landing.types import PlatformGeometry


class Variant(AgentController):
    """AgentController with the rejected ideas as switches (``dwell``, ``zoom``, ``gate``)."""

    def __init__(self, *args, dwell: int = 0, zoom: int = 0, gate: bool = False, **kw) -> None:
        super().__init__(*args, **kw)
        self.dwell, self.zoom, self.gate = dwell, zoom, gate
        self.last = np.zeros((2, self.n), dtype=np.int64)
        self.since = np.full((2, self.n), 10**6)
        self.t_s = np.zeros(self.n)

    def reset(self, mask: np.ndarray) -> None:
        super().reset(mask)
        mask = np.asarray(mask, dtype=bool)
        self.last[:, mask], self.since[:, mask], self.t_s[mask] = 0, 10**6, 0.0

    def axis_states(self, rel, axis, sign, which):
        st = super().axis_states(rel, axis, sign, which)
        c = self.case
        p = np.clip(sign * rel.position_m[:, axis] / c.p_max_m, -1, 1)
        v = np.clip(sign * rel.velocity_m_s[:, axis] / c.v_max_m_s, -1, 1)
        a = np.clip(sign * rel.acceleration_m_s2[:, axis] / c.a_max_m_s2, -1, 1)
        for z in range(1, self.zoom + 1):
            goal = (st[:, 0] == self.final) & (st[:, 1] == 1) & (st[:, 2] == 1)
            if not goal.any():
                break
            zs = self.disc.discretize(p / c.sigma ** (2 * z), v / c.sigma ** z, a, self.idx[which], self.final)
            st = np.where(goal[:, None], zs, st)
        return st

    def _axis(self, rel, axis, sign, which):
        if not self.dwell:
            return super()._axis(rel, axis, sign, which)
        action = self.agent.greedy(self.axis_states(rel, axis, sign, which))
        delta = np.where(action == 0, 1, np.where(action == 1, -1, 0))
        delta = np.where((delta != 0) & (delta == -self.last[which]) & (self.since[which] < self.dwell), 0, delta)
        new = np.clip(self.idx[which] + delta, 0, 2 * self.case.n_theta)
        moved = new != self.idx[which]
        self.last[which] = np.where(moved, new - self.idx[which], self.last[which])
        self.since[which] = np.where(moved, 0, self.since[which] + 1)
        self.idx[which] = new

    def __call__(self, rel, setpoints):
        out = super().__call__(rel, setpoints)
        self.t_s += 1.0 / self.rate_hz
        if self.gate:
            h = -rel.position_m[:, 2] - self.law.touchdown_height_m
            fast = np.linalg.norm(rel.velocity_m_s[:, :2], axis=1) > 0.1
            out.v_z_m_s = np.where((h < 0.1) & fast & (self.t_s < 21.0), 0.0, out.v_z_m_s)
        return out


def variants(cfg) -> dict:
    robust = setpoint_law(dataclasses.replace(cfg, train=dataclasses.replace(
        cfg.train, method=Method.ROBUST)))
    fast = dataclasses.replace(robust, v_descent_m_s=0.15)
    out = {"paper": ({}, PAPER_LAW), "flare": ({}, robust), "flare-fast": ({}, fast),
           "gate": ({"gate": True}, fast)}
    kw = {"deck_top_m": robust.touchdown_height_m - cfg.body.collision_bottom_m,
          "vehicle_half_height_m": cfg.body.collision_bottom_m}
    for m in (1, 2):
        suf = "" if m == 1 else "-m2"
        d = lambda **a: SetpointLaw.derived(cfg.case, attitude_mean_samples=m, **kw, **a)
        out["level" + suf] = ({}, d(flare=False, level=True, level_index=False))
        out["ilevel" + suf] = ({}, d(flare=False, level=True, level_index=True))
        out["ilevel14" + suf] = ({}, d(flare=False, level=True, level_tilt_deg=14.5, level_index=True))
        out["ilevel14-flare" + suf] = ({}, d(flare=True, level=True, level_tilt_deg=14.5, level_index=True))
        for hcm in (3, 5, 10):
            out[f"level14-h{hcm}" + suf] = ({}, dataclasses.replace(d(flare=False, level=True), level_height_m=hcm / 100))
        for hcm in (10, 20):
            out[f"level14-f{hcm}" + suf] = ({}, d(flare=False, level=True, level_height_m=hcm / 100,
                                                 height_filter_gain=0.1))
            out[f"level14-f{hcm}-flare" + suf] = ({}, d(flare=True, level=True, level_height_m=hcm / 100,
                                                       height_filter_gain=0.1))
        out["l10gate" + suf] = ({}, d(flare=False, level=True, gate=True, level_height_m=0.1))
        out["l10gate-fast" + suf] = ({}, d(flare=False, level=True, gate=True, level_height_m=0.1, approach_s=14.0))
        out["l10gate-flare-fast" + suf] = ({}, d(flare=True, level=True, gate=True, level_height_m=0.1,
                                                approach_s=14.0))
        for tau in (10, 20):
            out[f"l10gate-fast-lp{tau}" + suf] = ({}, d(flare=False, level=True, gate=True, level_height_m=0.1,
                                                       approach_s=14.0, gate_filter_s=tau / 100))
            out[f"gate-fast-lp{tau}" + suf] = ({}, d(flare=False, gate=True, approach_s=14.0, gate_filter_s=tau / 100))
        for t in (13, 14):
            out[f"level{t}" + suf] = ({}, d(flare=False, level=True, level_tilt_deg=float(t)))
            out[f"level{t}-flare" + suf] = ({}, d(flare=True, level=True, level_tilt_deg=float(t)))
        out["level-flare" + suf] = ({}, d(flare=True, level=True))
        out["lgate" + suf] = ({}, d(flare=False, level=True, gate=True))
        out["lgate-flare" + suf] = ({}, d(flare=True, level=True, gate=True))
        out["lgate-fast" + suf] = ({}, d(flare=False, level=True, gate=True, approach_s=14.0))
        out["lgate-flare-fast" + suf] = ({}, d(flare=True, level=True, gate=True, approach_s=14.0))
        out["gate-fast" + suf] = ({}, d(flare=False, gate=True, approach_s=14.0))
    for m in (1, 2):  # the capture (SetpointLaw.capture_*): capH-vK[-m2], below H cm with k_v = K deg per m/s
        for hcm in (20, 40, 60):
            for kv in (8, 12, 16):
                law = dataclasses.replace(SetpointLaw.derived(cfg.case, attitude_mean_samples=m, flare=False, **kw,
                                                              capture_height_m=hcm / 100),
                                          capture_velocity_gain_rad_per_m_s=np.radians(kv))
                out[f"cap{hcm}-v{kv}" + ("" if m == 1 else "-m2")] = ({}, law)
    for k in (2, 3, 4):
        out[f"mean{k}"] = ({}, SetpointLaw(attitude_mean_samples=k))
    for d in (1, 2, 3):
        out[f"dwell{d}"] = ({"dwell": d}, PAPER_LAW)
    for z in (1, 2, 3):
        out[f"zoom{z}"] = ({"zoom": z}, PAPER_LAW)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--seed", default=None, help="a trained seed (default: the run's agent)")
    ap.add_argument("--variants", default="paper,mean2,flare")
    ap.add_argument("--scenarios", default="static,rpm0.8,rpm1.6")
    ap.add_argument("--levels", default="noiseless")
    ap.add_argument("--trials", type=int, default=30)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    reg = build_registry()
    cfg, disc, agent, label = runlib.load_agent(reg, args.run_dir, args.seed)
    case = cfg.case
    table = variants(cfg)
    make_sim, make_motion = runlib.simulator_factory(reg, cfg, case), runlib.motion_factory(reg, case)
    seed = cfg.seed + runlib.EVAL_SEED_OFFSET
    results: dict = {"run": str(args.run_dir), "agent": str(label), "trials": args.trials, "variants": {}}
    for name in args.variants.split(","):
        switches, law = table[name]
        for sn in args.scenarios.split(","):
            scen = case.scenario(sn)
            for level in args.levels.split(","):
                vc = dataclasses.replace(cfg.vehicle, observer=dataclasses.replace(cfg.vehicle.observer,
                                                                                   **NOISE_LEVELS[level]))
                o = run_trials(lambda n: Variant(agent, disc, case, n, law=law, **switches), lambda n: make_sim(n),
                               lambda n: make_motion(scen, n), case, cfg.body, PlatformGeometry(size_xy_m=case.platform_size_m),
                               vc, args.trials, trial_seed(seed, sn, level, 0), true_vehicle=cfg.true_body,
                               touchdown=TouchdownConfig())
                vxy = o["touchdown_v_horizontal_m_s"]
                row = {"success": float(o["success"].mean()),
                       "median_v_vertical_m_s": float(np.nanmedian(o["touchdown_v_vertical_m_s"])),
                       "median_v_horizontal_m_s": float(np.nanmedian(vxy)),
                       "p95_v_horizontal_m_s": float(np.nanpercentile(vxy, 95)),
                       "median_offset_m": float(np.nanmedian(o["touchdown_error_m"])),
                       "jitter_per_s": float(np.mean(o["jitter_per_s"])),
                       "median_time_s": float(np.nanmedian(o["time_s"])),
                       "clean": float(np.mean(o["clean"])),
                       "median_td_v_horizontal_m_s": float(np.nanmedian(o["td_v_horizontal_m_s"])),
                       "p95_td_v_horizontal_m_s": float(np.nanpercentile(o["td_v_horizontal_m_s"], 95)),
                       "median_td_tilt_deg": float(np.nanmedian(o["td_tilt_deg"])),
                       "p95_td_tilt_deg": float(np.nanpercentile(o["td_tilt_deg"], 95)),
                       "tilted": float(np.mean(o["td_tilt_deg"] > 15)), "fast": float(np.mean(o["td_v_horizontal_m_s"] > 0.5))}
                results["variants"].setdefault(name, {}).setdefault(sn, {})[level] = row
                print(f"{name:10s} {sn:7s} {level:9s} succ {row['success']:.3f} v_z {row['median_v_vertical_m_s']:.3f} "
                      f"v_xy {row['median_v_horizontal_m_s']:.3f} (p95 {row['p95_v_horizontal_m_s']:.3f}) "
                      f"off {row['median_offset_m']:.3f} jit {row['jitter_per_s']:.2f} t {row['median_time_s']:.1f} "
                      f"| clean {row['clean']:.3f} td_vxy {row['median_td_v_horizontal_m_s']:.3f} "
                      f"(p95 {row['p95_td_v_horizontal_m_s']:.3f}) tilt {row['median_td_tilt_deg']:.1f} "
                      f"(p95 {row['p95_td_tilt_deg']:.1f}) tilted {row['tilted']:.3f} fast {row['fast']:.3f}",
                      flush=True)
    if args.out:
        args.out.write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
