"""First run on a fresh machine: numba compilation of the first ``landing run`` against a second.

A tiny ``landing run`` (one seed, a curriculum step ends after 2 successes in 3 episodes or 4
episodes, 2 validation and 2 evaluation trials per scenario) is timed twice in fresh processes
with an empty numba cache (``NUMBA_CACHE_DIR`` set to a new folder), then twice with the cache
the first run filled. The cold-minus-warm difference is the compilation a new user waits for
once. With ``--install`` the fresh-venv install time (``pip install .``) is measured too.

    python bench/first_run.py [--install] [--repeat 2] [--controller pi]

Prints JSON; the times are wall seconds on this machine (report ratios, machines differ).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TINY = """seeds = 1
validation_trials = 2
[train]
success_needed = 2
success_window = 3
max_episodes_per_step = 4
[eval]
trials = 2
batch = 2
noise = "none"
"""  # 2 trials, not 1: with one environment numpy's views are contiguous, which compiles
# kernel signatures no real run (N >= 2 everywhere) needs


def timed_run(python: str, work: Path, cache: Path, tag: str, extra: list[str]) -> float:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    cfg = work / "tiny.toml"
    cfg.write_text(TINY)
    t0 = time.perf_counter()
    subprocess.run([python, "-c", "from landing.cli import main; main()", "run", "--config", str(cfg),
                    "--out", str(work / f"run-{tag}"), "-q", "--json", *extra], check=True, env=env,
                   stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def compiled(cache: Path) -> list[str]:
    """Kernel signatures numba compiled and cached (one .nbc file each)."""
    return sorted(p.name for p in cache.rglob("*.nbc"))


def import_time(python: str, cache: Path) -> float:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    t0 = time.perf_counter()
    subprocess.run([python, "-c", "import landing.cli, landing.run"], check=True, env=env)
    return time.perf_counter() - t0


def install_time(work: Path) -> float:
    venv = work / "venv"
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    subprocess.run([str(venv / "bin" / "pip"), "install", "-q", str(ROOT)], check=True)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--install", action="store_true", help="also time 'pip install .' into a fresh venv")
    ap.add_argument("--repeat", type=int, default=2, help="cold and warm runs each (default 2)")
    ap.add_argument("--controller", default=None, help="also evaluate this controller in the run (e.g. pi)")
    args = ap.parse_args()
    out: dict[str, object] = {"machine": f"{platform.machine()} {os.cpu_count()} cores, {platform.system()}",
                              "python": platform.python_version()}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        python = sys.executable
        if args.install:
            out["install_s"] = round(install_time(work), 1)
            python = str(work / "venv" / "bin" / "python")
        extra = ["--controller", args.controller] if args.controller else []
        cold, warm = [], []
        for k in range(args.repeat):
            cache = work / f"numba-cache-{k}"
            cold.append(timed_run(python, work, cache, f"cold{k}", extra))
            out["compiled_signatures"] = compiled(cache)
            warm.append(timed_run(python, work, cache, f"warm{k}", extra))
            shutil.rmtree(cache, ignore_errors=True)
        out["import_s"] = round(import_time(python, work / "numba-cache-import"), 2)
        out["cold_run_s"] = [round(t, 2) for t in cold]
        out["warm_run_s"] = [round(t, 2) for t in warm]
        out["compile_s"] = round(min(cold) - min(warm), 2)
        out["cold_over_warm"] = round(min(cold) / min(warm), 2)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
