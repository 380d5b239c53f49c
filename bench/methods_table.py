"""Markdown tables of the method ablation from bench/results/{methods,ensembles,run}_*.json.

    python bench/methods_table.py > bench/results/methods.md
"""

from __future__ import annotations

import json
from pathlib import Path

RES = Path(__file__).parent / "results"
SCEN = ["static", "rpm0.4", "rpm0.8", "rpm1.2", "rpm1.6", "eight"]
PAPER = {"noiseless": [99, 99, 98, 99, 93, 93], "noisy": [97, 95, 98, 93, 85, 85]}


def row(label: str, values: list[float]) -> str:
    return f"| {label} | " + " | ".join(f"{v:.1f}" for v in values) + " |"


def main() -> None:
    out = ["# Method ablation (raw files beside this one)", ""]
    for level in ("noiseless", "noisy"):
        out += [f"## Success [%], {level}: mean / worst / best seed, and the seeds' ensemble", "",
                "| variant | " + " | ".join(SCEN) + " |", "|---|" + "---|" * len(SCEN)]
        for p in sorted(RES.glob("methods_*.json")):
            d = json.loads(p.read_text())
            s = d["summary"][level]
            n, t = len(d["seeds"]), d["trials"]
            tag = f"{d['tag']} ({n} seeds x {t} trials)"
            out += [row(f"{tag} mean", s["mean"]), row(f"{tag} worst", s["worst"]), row(f"{tag} best", s["best"]),
                    row(f"{tag} ensemble of all {n}", d["ensemble"][level])]
        for p in sorted(RES.glob("ensembles_*.json")):
            d = json.loads(p.read_text())
            for e in d["ensembles"]:
                out.append(row(f"{d['tag']}: ensemble of {', '.join(e['members'])} (member gate {e.get('gate')}, "
                               f"{d['trials']} trials)", e[level]))
        runs = sorted(RES.glob("run_*.json")) + [RES.parent.parent / "docs" / "data" / "default_run.json"]
        for p in runs:
            try:
                d = json.loads(p.read_text())
            except ValueError:
                continue
            rates = [100 * d["eval"]["success_rate"][s][level] for s in SCEN]
            label = f"`landing run` {p.stem[4:] if p.stem.startswith('run_') else 'paper (docs/data, 4 seeds)'}: " \
                    f"agent {d['selected_seed']}"
            if "ensemble_of" in d:
                label += f" of {d['ensemble_of']}"
            out.append(row(f"{label}, {d['eval']['trials']} trials, {d['wall_s']:.0f} s", rates))
        out += [row("paper, selected agent", PAPER[level]), ""]
    print("\n".join(out))


if __name__ == "__main__":
    main()
