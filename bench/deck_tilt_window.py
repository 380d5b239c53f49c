"""How far above the touchdown height the deck-tilt bound should act, on the noisy static 15 deg incline.

    python bench/deck_tilt_window.py RUN [RUN ...] --out FILE.json [--heights 0.05,0.07,0.1] [--trials 300]

For each run (a default run copied with heave tracking and the deck approach, as in
docs/RESULTS.md "The deck-tilt bound") and each ``deck_tilt_height_m``, the run's agent and the
PI beside it (which bounds alike, at the same height) on a deck pitched 15 deg, with the paper's
noise, ``--trials`` landings on one evaluation stream (seed 777). One markdown row per run and
height: clean landings, agent / PI, and the tilt to the deck at first contact (median / p95, deg).
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from landing import runs as runlib
from landing.artifacts import write_json
from landing.plugins.ctrl_pi import PIConfig
from landing.registry import build_registry
from landing.scenarios import scenario_from_table

DECK = {"name": "incline-15", "motion": "incline", "pitch_deg": 15.0}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+")
    parser.add_argument("--out", required=True)
    parser.add_argument("--trials", type=int, default=300)
    parser.add_argument("--heights", default="0.05,0.07,0.1", help="comma-separated deck_tilt_height_m values (m)")
    args = parser.parse_args()
    try:
        heights = [float(h) for h in args.heights.split(",")]
    except ValueError:
        raise SystemExit(f"--heights {args.heights!r}: give comma-separated heights in metres, e.g. 0.05,0.07") from None
    reg = build_registry()
    rows = []
    for run in args.runs:
        cfg0, disc, agent, _ = runlib.load_agent(reg, Path(run), None)
        ev = dataclasses.replace(cfg0.eval, trials=args.trials, batch=min(args.trials, 300), noise="paper")
        deck = scenario_from_table(reg, cfg0.case, DECK, 0)
        for h in heights:
            mo = dataclasses.replace(cfg0.train.method_options, deck_tilt=True, deck_tilt_height_m=h)
            cfg = dataclasses.replace(cfg0, train=dataclasses.replace(cfg0.train, method_options=mo))
            a = runlib.evaluate_agent(reg, cfg, disc, agent, [deck], ev, 777)["metrics"][DECK["name"]]["noisy"]
            p = runlib.evaluate_controller(reg, cfg, "pi", PIConfig(), [deck], ev, 777)["metrics"][DECK["name"]]["noisy"]
            row = {"run": Path(run).name, "deck_tilt_height_m": h}
            for who, m in (("agent", a), ("pi", p)):
                row[who] = {"clean": round(m["clean_rate"] * args.trials), "success": round(m["success_rate"] * args.trials),
                            "tilt_deg": m["tilt_deg"]}
            rows.append(row)
            t = lambda m: f"{m['tilt_deg']['median']:.1f} / {m['tilt_deg']['p95']:.1f}"  # noqa: E731
            print(f"| {row['run']} | {h:g} | {row['agent']['clean']} / {row['pi']['clean']} | {t(a)} ; {t(p)} |",
                  flush=True)
    write_json(Path(args.out), {"trials": args.trials, "scenario": DECK, "noise": "paper", "eval_seed": 777,
                                "rows": rows})


if __name__ == "__main__":
    main()
