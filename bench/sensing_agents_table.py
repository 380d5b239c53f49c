"""Agents trained with and without the sensing chain, on sensing suites: one markdown row each.

    python bench/sensing_agents_table.py LABEL=FILE.json [LABEL=FILE.json ...]

FILE is a ``landing eval RUN --suite SUITE --controller pi --noise none --out FILE`` results file
(the run's agent and the PI on the same trials). A row: the label, then per cell the agent's
success / clean rate [%], then the PI's, then the agent's worst cell. Issue 25 item 6's
ablation in docs/RESULTS.md is made of these rows.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def cells(result: dict) -> dict[str, dict]:
    """scenario -> the metrics of its one noise level."""
    metrics = result.get("metrics", result)
    out = {}
    for scenario, levels in metrics.items():
        if isinstance(levels, dict):
            for level in levels.values():
                if isinstance(level, dict) and "success_rate" in level:
                    out[scenario] = level
    return out


def row(label: str, path: Path) -> str:
    results = json.loads(path.read_text())["results"]
    agent = next((k for k in results if "seed" in k), None)
    controller = next((k for k in results if k != agent), None)
    if agent is None or controller is None:
        raise SystemExit(f"{path}: need the run's agent and a controller in 'results' (found {list(results)}); "
                         f"evaluate with --controller pi")
    a, c = cells(results[agent]), cells(results[controller])
    fmt = [f"{100 * a[s]['success_rate']:.0f} / {100 * a[s]['clean_rate']:.0f}" for s in a]
    ref = [f"{100 * c[s]['success_rate']:.0f} / {100 * c[s]['clean_rate']:.0f}" for s in a]
    worst = min(a, key=lambda s: a[s]["success_rate"])
    return f"| {label} | {' | '.join(fmt)} | {' | '.join(ref)} | {worst} {100 * a[worst]['success_rate']:.0f} |"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("files", nargs="+", metavar="LABEL=FILE")
    args = parser.parse_args()
    header = None
    for item in args.files:
        label, _, name = item.partition("=")
        if not name:
            raise SystemExit(f"'{item}': give LABEL=FILE.json")
        path = Path(name)
        if header is None:
            results = json.loads(path.read_text())["results"]
            names = list(cells(next(iter(results.values()))))
            header = (f"| agent | {' | '.join(f'{n} agent' for n in names)} | {' | '.join(f'{n} PI' for n in names)}"
                      f" | worst cell |")
            print(header)
            print("|" + "---|" * (2 * len(names) + 2))
        print(row(label, path))


if __name__ == "__main__":
    main()
