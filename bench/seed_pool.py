"""Every seed of one training variant, pooled over several bench/methods.py files.

Reads bench/results/methods_<tag>.json for each tag (same variant, disjoint seeds) and prints,
per cell of the paper's table, the mean / worst / best seed, and how many seeds reach 96 % on
all six noiseless scenarios (the robust-agent issue's bar for a single seed).

    python bench/seed_pool.py --tags extra1_rand_s8,rand_pool_8,rand_pool_32 --name "finer step + randomized"
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

RES = Path(__file__).parent / "results"
SCEN = ["static", "rpm0.4", "rpm0.8", "rpm1.2", "rpm1.6", "eight"]


def pool(tags: list[str]) -> tuple[dict[str, np.ndarray], int, list[int]]:
    rates: dict[str, list] = {"noiseless": [], "noisy": []}
    trials, episodes = None, []
    for tag in tags:
        d = json.loads((RES / f"methods_{tag}.json").read_text())
        trials = d["trials"] if trials is None else trials
        if d["trials"] != trials:
            raise SystemExit(f"{tag}: {d['trials']} trials per cell, the others {trials}; pool equal protocols only")
        for s in d["seeds"]:
            for lv in rates:
                rates[lv].append(d["per_seed"][str(s)][lv])
        if d.get("train"):
            episodes += [s["episodes"] for s in d["train"]["seeds"]]
    return {lv: np.array(v) for lv, v in rates.items()}, trials, episodes


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tags", required=True)
    ap.add_argument("--name", default=None)
    args = ap.parse_args()
    rates, trials, episodes = pool(args.tags.split(","))
    n = len(rates["noiseless"])
    name = args.name or args.tags
    print(f"| {name} ({n} seeds x {trials} trials) | " + " | ".join(SCEN) + " |")
    print("|---|" + "---|" * len(SCEN))
    for lv in ("noiseless", "noisy"):
        r = rates[lv]
        for what, f in (("mean", np.mean), ("worst", np.min), ("best", np.max)):
            print(f"| {lv} {what} | " + " | ".join(f"{v:.1f}" for v in f(r, axis=0)) + " |")
    ok = int((rates["noiseless"] >= 96).all(axis=1).sum())
    print(f"\nseeds at >= 96 % on all six noiseless: {ok} of {n}")
    if episodes:
        print(f"episodes per seed: mean {np.mean(episodes):.0f}, min {min(episodes)}, max {max(episodes)}")


if __name__ == "__main__":
    main()
