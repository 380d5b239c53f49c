"""Whole `landing run`s back to back: an old commit's default against this checkout's.

Each command first flies a tiny warm-up run (bench/first_run.py's config) so numba's cache is
filled, then the timed run; wall and CPU time (children's resource usage) are recorded beside
the run's own training wall time from its summary. Run it on an otherwise idle machine:

    python bench/speed_whole_run.py --old-python ../venv_old/bin/python --out bench/results/speed_whole_run.json

Rows: the old commit's default; this checkout's ``--method paper`` and default (robust) run, each
in one process (``--workers 1``) and as ``landing run`` starts them (``--workers auto``: the
evaluation cells on every core of the machine).

(the old interpreter has the old commit installed, e.g. ``git worktree add ../old 4f08110`` and
``python3 -m venv ../venv_old && ../venv_old/bin/pip install -e ../old``).
"""
from __future__ import annotations

import argparse
import json
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from first_run import TINY  # noqa: E402


def landing(python: str, *args: str) -> list[str]:
    return [python, "-c", "from landing.cli import main; main()", *args]


def timed(cmd: list[str], cwd: Path) -> tuple[float, float]:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=cwd)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--old-python", required=True, help="interpreter with the old commit installed")
    ap.add_argument("--old-label", default="4f08110")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    runs = [(f"landing run at {args.old_label} (its default)", args.old_python, []),
            ("landing run --method paper --workers 1 (now, one process)", sys.executable,
             ["--method", "paper", "--workers", "1"]),
            ("landing run --method paper (now, workers auto)", sys.executable, ["--method", "paper"]),
            ("landing run --workers 1 (now, the default method in one process)", sys.executable, ["--workers", "1"]),
            ("landing run (now, its defaults: robust, workers auto)", sys.executable, [])]
    rows = []  # each run in a scratch folder: a checkout's own metadata on sys.path must not leak into another's
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        (work / "tiny.toml").write_text(TINY)
        for k, (label, python, extra) in enumerate(runs):
            subprocess.run(landing(python, "run", "--config", str(work / "tiny.toml"), "--out", str(work / f"warm{k}"),
                                   "--json"), check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=work)
            out = work / f"run{k}"
            wall, cpu = timed(landing(python, "run", *extra, "--out", str(out), "--json"), work)
            summary = json.loads((out / "summary.json").read_text())
            rows.append({"run": label, "wall_s": wall, "cpu_s": cpu, "train_wall_s": summary["train"]["wall_s"],
                         "eval": summary["eval"]["success_rate"]})
            print(f"{label}: wall {wall:.1f} s, CPU {cpu:.1f} s, training {summary['train']['wall_s']:.1f} s", flush=True)
    base = rows[0]["wall_s"]
    for r in rows:
        r["ratio_to_old"] = base / r["wall_s"]
    Path(args.out).write_text(json.dumps({"runs": rows, "machine": f"{platform.machine()} {platform.node()}",
                                          "date": time.strftime("%Y-%m-%d %H:%M")}, indent=1))


if __name__ == "__main__":
    main()
