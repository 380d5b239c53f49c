"""The end-to-end deploy tests in lockstep, 10 times, with both cores kept busy by other processes.

Issue 13's proof that the lockstep landings cannot flake on a loaded machine. One idle round
first (the reference), then ``--rounds`` rounds with ``--burners`` processes spinning at 100 %
CPU (default: one per core). Each round runs the lockstep tests of tests/test_deploy.py
(``LOCKSTEP_TESTS``) in a fresh pytest and compares the PI landing's logged trajectory
(flight.csv, every 10 ms sample: vehicle and platform positions, set-points) with the idle
round's, sample by sample. Bounded: every pytest round has a timeout, the burners stop with the
script (and by themselves after ``--max-minutes``), and the script stops after
``--max-minutes`` whatever is left.

    python bench/stress_deploy.py            # 1 idle + 10 loaded rounds, prints a summary table
    python bench/stress_deploy.py --rounds 3 --json bench/results/stress_deploy.json
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LOCKSTEP_TESTS = ("pi_lands_on_the_moving_platform or tiny_agent or trajectory_in_lockstep "
                  "or other_systems_and_components")
COMPARED = ("t_s", "vehicle_x_m", "vehicle_y_m", "vehicle_z_m", "platform_x_m", "platform_y_m", "roll_sp_rad",
            "pitch_sp_rad", "thrust_sp_n", "touchdown")


def burner(seconds: float) -> subprocess.Popen:
    """A process that keeps one core at 100 % for ``seconds`` (then exits by itself)."""
    code = f"import time\nend = time.monotonic() + {seconds}\nwhile time.monotonic() < end:\n    pass\n"
    return subprocess.Popen([sys.executable, "-c", code])


def landing_log(base: Path) -> list[dict[str, str]] | None:
    found = sorted(base.glob("test_pi_lands_on_the_moving_pl*/flight.csv"))
    if not found:
        return None
    with open(found[0], newline="") as fh:
        return list(csv.DictReader(fh))


def compare(ref: list[dict[str, str]] | None, rows: list[dict[str, str]] | None) -> str:
    if ref is None or rows is None:
        return "no log"
    if len(ref) != len(rows):
        return f"{len(rows)} samples vs {len(ref)}"
    diff = sum(1 for a, b in zip(ref, rows) for k in COMPARED if a[k] != b[k])
    return "identical" if diff == 0 else f"{diff} fields differ"


def one_round(k: int, out: Path, timeout_s: float) -> dict:
    base = out / f"round{k}"
    t0 = time.monotonic()
    proc = subprocess.run([sys.executable, "-m", "pytest", "tests/test_deploy.py", "-q", "-p", "no:cacheprovider",
                           "-k", LOCKSTEP_TESTS, f"--basetemp={base}"], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout_s)
    tail = proc.stdout.strip().splitlines()[-1] if proc.stdout.strip() else proc.stderr[-200:]
    return {"round": k, "passed": proc.returncode == 0, "summary": tail, "wall_s": round(time.monotonic() - t0, 1),
            "log": landing_log(base), "failures": proc.stdout[-3000:] if proc.returncode else ""}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=10)
    ap.add_argument("--burners", type=int, default=os.cpu_count() or 2)
    ap.add_argument("--max-minutes", type=float, default=40.0)
    ap.add_argument("--out", type=Path, default=Path("/tmp/stress_deploy"))
    ap.add_argument("--json", type=Path, default=None, help="also write the summary here")
    args = ap.parse_args()
    stop_at = time.monotonic() + args.max_minutes * 60
    args.out.mkdir(parents=True, exist_ok=True)
    results = [one_round(0, args.out, 600)]
    ref = results[0]["log"]
    burners = [burner(args.max_minutes * 60) for _ in range(args.burners)]
    try:
        for k in range(1, args.rounds + 1):
            left = stop_at - time.monotonic()
            if left < 60:
                print(f"stopping after {k - 1} loaded rounds: --max-minutes reached", file=sys.stderr)
                break
            results.append(one_round(k, args.out, min(left, 900)))
            r = results[-1]
            print(f"round {k}: {'pass' if r['passed'] else 'FAIL'} ({r['summary']}), {r['wall_s']} s, "
                  f"landing trajectory vs idle: {compare(ref, r['log'])}", flush=True)
    finally:
        for b in burners:
            b.kill()
            b.wait()
    loaded = results[1:]
    same = sum(compare(ref, r["log"]) == "identical" for r in loaded)
    print(f"\nidle round: {'pass' if results[0]['passed'] else 'FAIL'} ({results[0]['summary']}), "
          f"{results[0]['wall_s']} s")
    print(f"loaded rounds ({args.burners} burners on {os.cpu_count()} cores): "
          f"{sum(r['passed'] for r in loaded)}/{len(loaded)} passed; landing trajectory identical to the idle "
          f"round's in {same}/{len(loaded)}; median wall {sorted(r['wall_s'] for r in loaded)[len(loaded) // 2] if loaded else 0} s")
    for r in results:
        if not r["passed"]:
            print(f"--- round {r['round']} failures:\n{r['failures']}")
    if args.json:
        summary = [{k: v for k, v in r.items() if k != "log"} | {"trajectory_vs_idle": compare(ref, r["log"])}
                   for r in results]
        args.json.write_text(json.dumps({"burners": args.burners, "cores": os.cpu_count(), "rounds": summary},
                                        indent=2))
    return 0 if all(r["passed"] for r in results) and same == len(loaded) else 1


if __name__ == "__main__":
    sys.exit(main())
