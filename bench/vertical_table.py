"""The learned vertical axis against the same run without it, cell by cell, the PI beside.

    python bench/vertical_table.py WITH.json WITHOUT.json

WITH and WITHOUT are ``landing eval RUN --suite deck --controller pi --out FILE`` results of one
run flown with its vertical agent and of a copy with ``vertical_agent = false`` in its
``config.toml`` (the same horizontal tables and trials: the difference is the vertical agent).
A row per cell: success and clean rate [%], the median closing speed into the deck at the first
contact [m/s], the deck's own vertical speed at that contact against its mean over the trial
until then (medians) and the median time to touchdown [s], for the agent with its vertical agent,
the agent without it, and the PI (from WITH). Then the medians over the heaving cells of the
heave at contact as a share of its mean.
"""

from __future__ import annotations

import json
import statistics
import sys


def median(m: dict, key: str) -> float:
    value = m.get(key)
    if isinstance(value, dict):
        value = value.get("median")
    return float("nan") if value is None else float(value)


def split(path: str) -> tuple[dict, dict]:
    results = json.load(open(path))["results"]
    agent = next(k for k in results if "seed" in k)
    ctrl = next(k for k in results if k != agent)
    return results[agent]["metrics"], results[ctrl]["metrics"]


def cell(m: dict) -> str:
    return (f"{100 * m['success_rate']:.0f} / {100 * m['clean_rate']:.0f}, {median(m, 'v_down_m_s'):.2f}, "
            f"{median(m, 'deck_heave_m_s'):.2f} / {median(m, 'deck_heave_mean_m_s'):.2f}, "
            f"{median(m, 'time_to_touchdown_s'):.1f}")


def main() -> None:
    if len(sys.argv) != 3:
        raise SystemExit(__doc__.strip().splitlines()[2].strip())
    with_v, pi = split(sys.argv[1])
    without, _ = split(sys.argv[2])
    print("| cell | with the vertical agent | without it | the PI |")
    print("|---|---|---|---|")
    shares: dict[str, list[float]] = {"with": [], "without": [], "pi": []}
    for scenario, levels in with_v.items():
        for level, a in levels.items():
            b, p = without[scenario][level], pi[scenario][level]
            print(f"| {scenario} {level} | {cell(a)} | {cell(b)} | {cell(p)} |")
            for name, m in (("with", a), ("without", b), ("pi", p)):
                mean = median(m, "deck_heave_mean_m_s")
                if mean > 0.05:
                    shares[name].append(median(m, "deck_heave_m_s") / mean)
    for name, values in shares.items():
        if values:
            print(f"{name}: heave at contact / its mean, median over {len(values)} heaving cells: "
                  f"{statistics.median(values):.2f} (range {min(values):.2f}-{max(values):.2f})")


if __name__ == "__main__":
    main()
