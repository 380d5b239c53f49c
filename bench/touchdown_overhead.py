"""Evaluation wall time with and without the post-touchdown phase, back to back (the PI, the same 150 trials on static, rpm1.6, eight; MuJoCo, one process).

    python bench/touchdown_overhead.py
"""
import time, dataclasses, json
from landing.registry import build_registry
from landing.runs.config import load_run_config
from landing.evaluation.outcomes import TouchdownConfig
from landing.runs.pipeline import evaluate_controller
reg = build_registry()
cfg = load_run_config(reg, {}, {"controller": "pi"}, {"eval": {"trials": 150, "batch": 150, "noise": "none", "workers": 1}})
name, cc = cfg.component("controller")
out = {}
for rep in range(2):
    for td in (None, TouchdownConfig()):
        t = time.perf_counter()
        evaluate_controller(reg, cfg, name, cc, ["static", "rpm1.6", "eight"], dataclasses.replace(cfg.eval, touchdown=td), 7)
        dt = time.perf_counter() - t
        out.setdefault("with" if td else "without", []).append(dt)
        print("post-touchdown phase", td is not None, f"{dt:.1f} s", flush=True)
print(json.dumps(out))
