"""The deck suite's table: the run's agent beside the controller, cell by cell, with the deck's heave.

    python bench/deck_suite_table.py FILE.json

FILE is a ``landing eval RUN --suite deck --controller pi --out FILE`` results file. A row per
cell: success and clean rate [%] (agent / controller), the median vertical speed relative to the
deck at the first contact [m/s], the deck's own vertical speed at that contact against its mean
over the trial until then (medians, agent ; controller), and the timeouts.
"""

from __future__ import annotations

import json
import sys


def median(m: dict, key: str) -> float:
    value = (m.get(key) or {}).get("median")
    return float("nan") if value is None else value


def main() -> None:
    if len(sys.argv) != 2:
        raise SystemExit(__doc__.strip().splitlines()[2].strip())
    results = json.load(open(sys.argv[1]))["results"]
    agent = next(k for k in results if "seed" in k)
    ctrl = next(k for k in results if k != agent)
    for scenario, levels in results[agent]["metrics"].items():
        for level, a in levels.items():
            p = results[ctrl]["metrics"][scenario][level]
            print(f"| {scenario} {level} | {100 * a['success_rate']:.0f} / {100 * p['success_rate']:.0f} | "
                  f"{100 * a['clean_rate']:.0f} / {100 * p['clean_rate']:.0f} | "
                  f"{median(a, 'v_down_m_s'):.3f} / {median(p, 'v_down_m_s'):.3f} | "
                  f"{median(a, 'deck_heave_m_s'):.2f} / {median(a, 'deck_heave_mean_m_s'):.2f} ; "
                  f"{median(p, 'deck_heave_m_s'):.2f} / {median(p, 'deck_heave_mean_m_s'):.2f} | "
                  f"{a['timeouts']} / {p['timeouts']} |")


if __name__ == "__main__":
    main()
