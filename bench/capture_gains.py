"""The capture's gains (docs/METHOD_VERTICAL.md section 7) on several runs' agents, same trials.

    python bench/capture_gains.py RUN_DIR [RUN_DIR ...] [--gains 12:3,18:2,18:2@100,18:2@100x4] [--trials 150]
        [--workers N] [--out F.json]

Each run's agent (its voting ensemble, as `landing eval` flies it) flies the run's own set-point
law with the capture's k_v (deg per m/s) and k_p (1/s) replaced by each ``KV:KP`` pair
(``KV:KP@RATE``: the capture recomputed at RATE Hz, ``capture_rate_hz``, else the run's;
``KV:KP@RATExK``: every K ticks from the mean of K, ``capture_mean_samples``, else 1), on the
final evaluation's trial draws of the paper's twelve cells (the six scenarios, noiseless and
with the paper's noise; `landing eval`'s protocol, :func:`landing.runs.evaluate_agent`), so the
pairs differ by the gains alone. Prints per run and pair the
worst clean cell, the cells below 99 % clean, and the means over the twelve cells of the median
horizontal speed at the engine's first contact and of the median offset at the paper's
touchdown; then one row per cell.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
from landing import runs as runlib
from landing.learning.methods import setpoint_law
from landing.registry import build_registry

SCENARIOS = ("static", "rpm0.4", "rpm0.8", "rpm1.2", "rpm1.6", "eight")
LEVELS = ("noiseless", "noisy")


def gains(text: str) -> list[tuple[float, float, float | None, int]]:
    """``KV:KP[@RATE[xK]]`` items: (k_v deg per m/s, k_p 1/s, the capture's rate in Hz or None,
    the ticks it averages)."""
    out = []
    for item in text.split(","):
        pair, _, rate = item.partition("@")
        rate, _, k = rate.partition("x")
        try:
            kv, kp = (float(x) for x in pair.split(":"))
            hz = float(rate) if rate else None
            samples = int(k) if k else 1
        except ValueError:
            raise SystemExit(f"--gains {text!r}: give KV:KP, KV:KP@RATE or KV:KP@RATExK items, e.g. 12:3,18:2@100x4") from None
        if (not (0 < kv <= 100 and 0 < kp <= 100) or (hz is not None and not 0 <= hz <= 1000)
                or not 1 <= samples <= 100):
            raise SystemExit(f"--gains {text!r}: 0 < KV, KP <= 100, 0 <= RATE <= 1000 and 1 <= K <= 100, e.g. "
                             f"12:3,18:2@100x4")
        out.append((kv, kp, hz, samples))
    return out


def damping(kv_deg: float, kp: float) -> tuple[float, float]:
    """Natural frequency (rad/s) and damping of p'' = -g k_v (p' + k_p p) (section 7)."""
    gk = 9.81 * math.radians(kv_deg)
    return math.sqrt(gk * kp), math.sqrt(gk / kp) / 2


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("run_dirs", type=Path, nargs="+")
    ap.add_argument("--gains", default="12:3,18:2")
    ap.add_argument("--trials", type=int, default=150)
    ap.add_argument("--workers", type=int, default=1, help="processes evaluating cells side by side")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    if args.out and args.out.exists():
        raise SystemExit(f"{args.out} exists: pass another --out")
    pairs = gains(args.gains)
    reg = build_registry()
    results: dict = {"trials": args.trials, "gains": [list(p) for p in pairs], "runs": {}}
    for run in args.run_dirs:
        cfg, disc, agent, label = runlib.load_agent(reg, run, None)
        mc = cfg.train.method_options
        if not setpoint_law(cfg).captures:
            raise SystemExit(f"{run}: its set-point law has no capture (the robust method's default has)")
        # the run's own evaluation protocol (landing eval's): its trial draws, both noise levels
        ev = dataclasses.replace(cfg.eval, trials=args.trials, batch=min(cfg.eval.batch, args.trials), noise="both",
                                 workers=args.workers)
        per_run = results["runs"].setdefault(str(run), {"agent": str(label), "seed": cfg.seed, "gains": {}})
        for kv, kp, hz, samples in pairs:
            options = dataclasses.replace(mc, capture_velocity_gain_deg_per_m_s=kv, capture_position_gain_per_s=kp,
                                          capture_rate_hz=mc.capture_rate_hz if hz is None else hz,
                                          capture_mean_samples=samples)
            fly = dataclasses.replace(cfg, train=dataclasses.replace(cfg.train, method_options=options))
            law = setpoint_law(fly)
            res = runlib.evaluate_agent(reg, fly, disc, agent, list(SCENARIOS), ev, cfg.seed + runlib.EVAL_SEED_OFFSET)
            cells = {}
            for sn in SCENARIOS:
                for level in LEVELS:
                    m = res["metrics"][sn][level]
                    cells[f"{sn} {level}"] = {
                        "success": m["success_rate"], "clean": m["clean_rate"], "fast": m["fast_rate"],
                        "median_td_v_horizontal_m_s": m["v_horizontal_m_s"]["median"],
                        "p95_td_v_horizontal_m_s": m["v_horizontal_m_s"]["p95"],
                        "median_td_v_down_m_s": m["v_down_m_s"]["median"],
                        "median_offset_m": m["median_touchdown_error_m"], "jitter_per_s": m["jitter_per_s"],
                        "setpoint_travel_deg_per_s": m["setpoint_travel_deg_per_s"]}
            worst = min(cells, key=lambda c: cells[c]["clean"])
            w, z = damping(kv, kp)
            key = f"{kv:g}:{kp:g}" + ("" if hz is None else f"@{hz:g}") + ("" if samples == 1 else f"x{samples}")
            per_run["gains"][key] = {"cells": cells, "natural_frequency_rad_s": w, "damping": z,
                                     "capture_rate_hz": law.capture_rate_hz, "capture_mean_samples": samples}
            rate = f", at {law.capture_rate_hz:g} Hz" if law.capture_rate_hz else ""
            rate += f" from the mean of {samples}" if samples > 1 else ""
            print(f"{run} (seed {cfg.seed}) k_v {kv:g} k_p {kp:g}{rate} (omega {w:.2f} rad/s, zeta {z:.2f}): "
                  f"worst clean {100 * cells[worst]['clean']:.1f} % ({worst}), "
                  f"cells < 99 %: {sum(c['clean'] < 0.99 for c in cells.values())}, "
                  f"worst success {100 * min(c['success'] for c in cells.values()):.1f} %, "
                  f"mean median v_xy {np.mean([c['median_td_v_horizontal_m_s'] for c in cells.values()]):.3f} m/s, "
                  f"mean median offset {np.mean([c['median_offset_m'] for c in cells.values()]):.3f} m, "
                  f"mean jitter {np.mean([c['jitter_per_s'] for c in cells.values()]):.2f} /s, "
                  f"mean travel {np.mean([c['setpoint_travel_deg_per_s'] for c in cells.values()]):.1f} deg/s", flush=True)
            for name, c in cells.items():
                print(f"    {name:17s} success {100 * c['success']:5.1f} clean {100 * c['clean']:5.1f} "
                      f"fast {100 * c['fast']:4.1f} v_xy {c['median_td_v_horizontal_m_s']:.3f} "
                      f"(p95 {c['p95_td_v_horizontal_m_s']:.3f}) v_z {c['median_td_v_down_m_s']:.3f} "
                      f"offset {c['median_offset_m']:.3f} jitter {c['jitter_per_s']:.2f} "
                      f"travel {c['setpoint_travel_deg_per_s']:.1f}")
    if args.out:
        tmp = args.out.with_suffix(args.out.suffix + ".tmp")
        tmp.write_text(json.dumps(results, indent=1))
        tmp.replace(args.out)


if __name__ == "__main__":
    main()
