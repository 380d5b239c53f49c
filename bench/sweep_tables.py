"""Tables of a `landing sweep` folder beside the paper's: training duration per curriculum step
(Table 'training time') and the ablation (three curriculum modes).

    python bench/sweep_tables.py runs/sweep-durations durations
    python bench/sweep_tables.py runs/sweep-ablation ablation
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

PAPER_MINUTES = {  # minutes per curriculum step, four agents (paper's training-duration table)
    "simulation-rpm0.8": ["112,109,112,119", "7,6,7,6", "7,6,7,6", "9,7,8,8", "8,8,10,9"],
    "simulation-rpm1.2": ["102,87,87,91", "6,5,5,5", "7,5,6,5", "8,6,7,7", "10,8,8,9"],
    "simulation-rpm1.6": ["92,83,88,90", "5,4,6,6", "6,5,9,6", "7,6,8,8", "8,8,8,9"],
    "hardware-rpm0.4": ["89,92,107,110", "5,4,5,6", "5,6,5,7", "6,7,6,8", "N.A."],
}
PAPER_TOTAL = {"simulation-rpm0.8": "143,136,144,148", "simulation-rpm1.2": "133,111,113,117",
               "simulation-rpm1.6": "118,106,119,119", "hardware-rpm0.4": "105,109,124,133"}
PAPER_ABLATION = {"no-transfer": ([57, 60, 59, 46, 42, 43], "520 min / 5767"),
                  "simultaneous": ([81, 86, 77, 74, 72, 72], "147 min / 1538"),
                  "sequential": ([99, 99, 98, 99, 93, 93], "118 min / 2113")}
SCEN = ["static", "rpm0.4", "rpm0.8", "rpm1.2", "rpm1.6", "eight"]


def cells(sweep: Path) -> list[dict]:
    out = []
    for d in sorted((sweep / "cells").iterdir()):
        f = d / "summary.json"
        if f.exists():
            s = json.loads(f.read_text())
            s["_case"], s["_mode"] = d.name.split("__")[0], d.name.split("__")[1]
            out.append(s)
    return out


def durations(sweep: Path) -> None:
    rows = cells(sweep)
    print("| case | step | episodes (4 seeds) | simulated minutes (4 seeds) | wall s (4 seeds) | paper: minutes at real time |")
    print("|---|---|---|---|---|---|")
    for case, paper in PAPER_MINUTES.items():
        mine = [r["train"]["seeds"][0] for r in rows if r["_case"] == case]
        if not mine:
            continue
        for k in range(max(len(m["episodes_per_step"]) for m in mine)):
            eps = ", ".join(str(m["episodes_per_step"][k]) for m in mine)
            sim = ", ".join(f"{m['sim_time_per_step_s'][k] / 60:.0f}" for m in mine)
            wall = ", ".join(f"{m['wall_per_step_s'][k]:.1f}" for m in mine)
            print(f"| {case} | {k} | {eps} | {sim} | {wall} | {paper[k]} |")
        tot_e = ", ".join(str(m["episodes"]) for m in mine)
        tot_s = ", ".join(f"{sum(m['sim_time_per_step_s']) / 60:.0f}" for m in mine)
        tot_w = ", ".join(f"{sum(m['wall_per_step_s']):.1f}" for m in mine)
        print(f"| {case} | total | {tot_e} | {tot_s} | {tot_w} | {PAPER_TOTAL[case]} |")


def ablation(sweep: Path) -> None:
    rows = cells(sweep)
    print("| curriculum | seeds | " + " | ".join(SCEN) + " | training: simulated min / episodes | unvisited pairs |")
    print("|---|---|" + "---|" * len(SCEN) + "---|---|")
    for mode in ("no-transfer", "simultaneous", "sequential"):
        mine = [r for r in rows if r["_mode"] == mode]
        if not mine:
            continue
        rates = np.array([[100 * r["eval"]["success_rate"][s]["noiseless"] for s in SCEN] for r in mine])
        sim = np.mean([r["train"]["sim_time_s"] / 60 for r in mine])
        eps = np.mean([r["train"]["seeds"][0]["episodes"] for r in mine])
        unv = ", ".join(str(r["train"]["seeds"][0]["unvisited_pairs"]) for r in mine)
        best = rates[np.argmax(rates.mean(axis=1))]
        print(f"| {mode}, mean | {len(mine)} | " + " | ".join(f"{x:.1f}" for x in rates.mean(axis=0))
              + f" | {sim:.0f} / {eps:.0f} | {unv} |")
        print(f"| {mode}, best seed | | " + " | ".join(f"{x:.1f}" for x in best) + " | | |")
        p, t = PAPER_ABLATION[mode]
        print(f"| {mode}, paper (one agent) | 1 | " + " | ".join(str(x) for x in p) + f" | {t} | |")


if __name__ == "__main__":
    {"durations": durations, "ablation": ablation}[sys.argv[2]](Path(sys.argv[1]))
