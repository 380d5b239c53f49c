"""Every seed of one training variant, pooled over several bench/methods.py files.

Reads bench/results/methods_<tag>.json for each tag (same variant, disjoint seeds) and prints,
per cell of the paper's table, the mean / worst / best seed, and how many seeds reach 96 % on
all six noiseless scenarios (the robust-agent issue's bar for a single seed).

    python bench/seed_pool.py --tags extra1_rand_s8,rand_pool_8,rand_pool_32 --name "finer step + randomized"
    python bench/seed_pool.py --ensembles --tags robust_m4_a,robust_m4_b   # ensembles as runs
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


def ensembles(tags: list[str], gate: str) -> None:
    """The ensembles of bench/ensembles.py files (one per block of seeds) as runs of a method."""
    rows = [e for t in tags for e in json.loads((RES / f"ensembles_{t}.json").read_text())["ensembles"]
            if str(e["gate"]) == gate]
    trials = {json.loads((RES / f"ensembles_{t}.json").read_text())["trials"] for t in tags}
    print(f"| {len(rows)} ensembles (gate {gate}, {'/'.join(map(str, trials))} trials) | " + " | ".join(SCEN) + " |")
    print("|---|" + "---|" * len(SCEN))
    for lv in ("noiseless", "noisy"):
        r = np.array([e[lv] for e in rows])
        for what, f in (("mean", np.mean), ("worst", np.min), ("best", np.max)):
            print(f"| {lv} {what} | " + " | ".join(f"{v:.1f}" for v in f(r, axis=0)) + " |")
    noiseless = np.array([e["noiseless"] for e in rows])
    both = np.concatenate([noiseless, np.array([e["noisy"] for e in rows])], axis=1)
    print(f"\nensembles at >= 96 % on all six noiseless: {int((noiseless >= 96).all(axis=1).sum())} of {len(rows)}")
    print(f"ensembles at >= 99 % on all twelve cells: {int((both >= 99).all(axis=1).sum())} of {len(rows)}")
    print(f"cells below 99 % over all ensembles: {int((both < 99).sum())} of {both.size}; "
          f"the lowest: {both.min():.1f}")
    print(f"members per ensemble: {sorted(len(e['members']) for e in rows)}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tags", required=True)
    ap.add_argument("--name", default=None)
    ap.add_argument("--ensembles", action="store_true", help="TAGS are bench/ensembles.py files: their ensembles")
    ap.add_argument("--gate", default="0.9")
    args = ap.parse_args()
    if args.ensembles:
        ensembles(args.tags.split(","), args.gate)
        return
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
