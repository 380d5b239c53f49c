"""The agent against the PI on the same trials, cell by cell: is a difference in clean landings real?

    python bench/paired_clean.py RESULTS.json [RESULTS.json ...] [--alpha 0.05] [--all]

Each file is a ``landing eval RUN --controller pi --out FILE`` result (one agent beside the PI).
Both fly the same trial draws (start positions, noise streams: ``trial_seed`` of the evaluation
seed, cell and batch), so the comparison is paired: per cell, ``b`` landings clean for the agent
and not for the PI, ``c`` the other way round, and McNemar's exact test (two-sided binomial on
the b + c discordant trials, p = 0.5) says whether the agent's clean rate differs from the PI's
beyond the trials' chance. One markdown row per cell where the agent's count is below the PI's
(every cell with ``--all``), and per file a summary: cells significantly above, not distinguishable,
significantly below (at ``--alpha``).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path


def mcnemar_p(b: int, c: int) -> float:
    """Exact two-sided McNemar p-value: twice the smaller binomial tail of b + c at 1/2, at most 1."""
    n, k = b + c, min(b, c)
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2.0 ** n
    return min(1.0, 2.0 * tail)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("files", nargs="+")
    parser.add_argument("--alpha", type=float, default=0.05)
    parser.add_argument("--all", action="store_true", help="a row for every cell, not only those below the PI")
    args = parser.parse_args()
    print("| file | cell | clean, agent / PI | agent only / PI only | p (McNemar) | verdict |")
    print("|---|---|---|---|---|---|")
    for f in args.files:
        try:
            data = json.loads(Path(f).read_text())
        except (OSError, ValueError) as e:
            raise SystemExit(f"{f}: not a readable results JSON ({e}); write one with landing eval RUN --controller pi --out FILE")
        res = data.get("results", data)
        agents = [k for k in res if k != "pi"]
        if "pi" not in res or len(agents) != 1 or "touchdowns" not in res["pi"]:
            raise SystemExit(f"{f}: needs one agent beside the PI with per-trial touchdowns "
                             f"(landing eval RUN --controller pi --out FILE)")
        a_td, p_td = res[agents[0]]["touchdowns"], res["pi"]["touchdowns"]
        counts = {"above": 0, "tie": 0, "below": 0}
        for cell in a_td:
            for level in a_td[cell]:
                a = [o == "clean" for o in a_td[cell][level]["outcome"]]
                p = [o == "clean" for o in p_td[cell][level]["outcome"]]
                b = sum(x and not y for x, y in zip(a, p))
                c = sum(y and not x for x, y in zip(a, p))
                pv = mcnemar_p(b, c)
                verdict = "tie" if pv >= args.alpha else ("above" if b > c else "below")
                counts[verdict] += 1
                if args.all or sum(a) < sum(p):
                    print(f"| {Path(f).name} | {cell} {level} | {sum(a)} / {sum(p)} of {len(a)} | {b} / {c} | {pv:.2f} | "
                          f"{verdict} |")
        print(f"| {Path(f).name} | **summary** | | | | significantly above on {counts['above']}, not distinguishable on "
              f"{counts['tie']}, significantly below on {counts['below']} (alpha {args.alpha:g}) |")


if __name__ == "__main__":
    main()
