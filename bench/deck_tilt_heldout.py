"""The deck-tilt bound on tilted decks the deck suite does not hold and its settings were not chosen on.

    python bench/deck_tilt_heldout.py RUN [RUN ...] --out FILE.json [--cells NAME,...]

For each run (a default run copied with heave tracking and the deck approach, as in
docs/RESULTS.md "The deck-tilt bound"), the run's agent and the PI beside it on three static
tilted decks (roll 12 deg; roll 8 with pitch 11 deg, 13.6 deg in all; pitch 13 deg carried on
rpm at 1.2 m/s; and, held out from the bound's yield off the deck's centre, two tilted decks that
travel: roll 12 deg on the eight, pitch 8 with roll 10 deg on rpm at 1.6 m/s), 50 trials per cell
and noise level on one evaluation stream, with the bound off
and on (``[train.method_options] deck_tilt``; the PI follows the agent). One markdown row per run,
cell and level: success / clean [%] agent ; PI, bound off -> on.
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

CELLS = [
    {"name": "roll-12", "motion": "incline", "roll_deg": 12.0, "pitch_deg": 0.0},
    {"name": "roll8-pitch11", "motion": "incline", "roll_deg": 8.0, "pitch_deg": 11.0},
    {"name": "pitch13-rpm1.2", "motion": "incline", "pitch_deg": 13.0, "horizontal": "rpm",
     "horizontal_config": {"speed_m_s": 1.2}},
    {"name": "roll12-eight", "motion": "incline", "roll_deg": 12.0, "pitch_deg": 0.0, "horizontal": "eight"},
    {"name": "pitch8-roll10-rpm1.6", "motion": "incline", "roll_deg": 10.0, "pitch_deg": 8.0, "horizontal": "rpm",
     "horizontal_config": {"speed_m_s": 1.6}},
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+")
    parser.add_argument("--out", required=True)
    parser.add_argument("--trials", type=int, default=50)
    parser.add_argument("--cells", help=f"comma-separated cells (default all: {', '.join(c['name'] for c in CELLS)})")
    args = parser.parse_args()
    names = [c["name"] for c in CELLS]
    chosen = names if args.cells is None else args.cells.split(",")
    if unknown := [c for c in chosen if c not in names]:
        raise SystemExit(f"--cells: unknown {', '.join(unknown)} (cells: {', '.join(names)})")
    reg = build_registry()
    rows = []
    for run in args.runs:
        cfg0, disc, agent, _ = runlib.load_agent(reg, Path(run), None)
        ev = dataclasses.replace(cfg0.eval, trials=args.trials, batch=args.trials, noise="both")
        seed = cfg0.seed + runlib.EVAL_SEED_OFFSET
        for table in (c for c in CELLS if c["name"] in chosen):
            deck = scenario_from_table(reg, cfg0.case, table, 0)
            got = {}
            for bound in (False, True):
                mo = dataclasses.replace(cfg0.train.method_options, deck_tilt=bound)
                cfg = dataclasses.replace(cfg0, train=dataclasses.replace(cfg0.train, method_options=mo))
                a = runlib.evaluate_agent(reg, cfg, disc, agent, [deck], ev, seed)["metrics"][table["name"]]
                p = runlib.evaluate_controller(reg, cfg, "pi", PIConfig(), [deck], ev, seed)["metrics"][table["name"]]
                got[bound] = (a, p)
            for level in got[True][0]:
                row = {"run": Path(run).name, "cell": table["name"], "level": level}
                for bound, tag in ((False, "off"), (True, "on")):
                    a, p = got[bound][0][level], got[bound][1][level]
                    row[tag] = {"agent": [a["success_rate"], a["clean_rate"]], "pi": [p["success_rate"], p["clean_rate"]]}
                rows.append(row)
                f = lambda r: f"{100 * r[0]:.0f} / {100 * r[1]:.0f}"  # noqa: E731
                print(f"| {row['run']} | {row['cell']} {level} | {f(row['off']['agent'])} ; {f(row['off']['pi'])} | "
                      f"{f(row['on']['agent'])} ; {f(row['on']['pi'])} |", flush=True)
    write_json(Path(args.out), {"trials": args.trials, "rows": rows})


if __name__ == "__main__":
    main()
