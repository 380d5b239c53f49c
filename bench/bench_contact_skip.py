"""Evaluation cost with and without the fused loop's contact skip (same trials, same outcomes).

The fused loop skips MuJoCo's collision detection over an agent interval in which no vehicle
can reach its platform or the ground (``landing.fastpath._out_of_reach``). This flies the
same 150-trial batches of the cascaded PI on rpm1.2 both ways, alternating, checks that every
outcome is identical, and prints CPU seconds of each way and their ratio:

    python bench/bench_contact_skip.py [--trials 150] [--repeats 3] [--out bench/results/contact_skip.json]
"""
import argparse
import dataclasses
import json
import time

import numpy as np

import landing.runs as runlib
from landing.plugins.sim_mujoco import _simulator
from landing.registry import build_registry
from landing.runs.config import load_run_config

ap = argparse.ArgumentParser()
ap.add_argument("--trials", type=int, default=150)
ap.add_argument("--repeats", type=int, default=3)
ap.add_argument("--scenario", default="rpm1.2")
ap.add_argument("--out", default=None, help="also write the JSON here")
args = ap.parse_args()
reg = build_registry()
cfg = load_run_config(reg, {}, {"controller": "pi"}, {})
ev = dataclasses.replace(cfg.eval, trials=args.trials, batch=args.trials, noise="none")
name, ctrl_cfg = cfg.component("controller")
original = _simulator.MujocoSimulator.compiled_step


def without_skip(self):
    return dataclasses.replace(original(self), skip_contacts=None)


def once(skip: bool) -> tuple[float, dict]:
    _simulator.MujocoSimulator.compiled_step = original if skip else without_skip
    c = time.process_time()
    res = runlib.evaluate_controller(reg, cfg, name, ctrl_cfg, [args.scenario], ev, 1_000_000)
    return time.process_time() - c, res["metrics"]


once(True)  # compile
times = {True: [], False: []}
ref = None
for _ in range(args.repeats):
    for skip in (False, True):
        t, m = once(skip)
        times[skip].append(t)
        ref = ref or m
        assert m == ref, "the contact skip changed an outcome"
out = {"scenario": args.scenario, "trials": args.trials, "cpu_s_with_skip": times[True],
       "cpu_s_without_skip": times[False], "ratio": float(np.median(times[False]) / np.median(times[True])),
       "machine": runlib.provenance().get("machine")}
print(json.dumps(out, indent=1))
if args.out:
    open(args.out, "w").write(json.dumps(out, indent=1))
