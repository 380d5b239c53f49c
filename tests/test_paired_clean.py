"""bench/paired_clean.py: the paired comparison RESULTS.md's deck chapter quotes."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).parent.parent / "bench" / "paired_clean.py"


def _module():
    spec = importlib.util.spec_from_file_location("paired_clean", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_mcnemars_exact_test_on_the_discordant_trials():
    p = _module().mcnemar_p
    assert p(6, 0) == pytest.approx(2 / 64)  # six to none: significant at 0.05
    assert p(5, 0) == pytest.approx(2 / 32)  # five to none: not
    assert p(0, 1) == 1.0 and p(0, 0) == 1.0 and p(7, 5) == p(5, 7)
    assert p(26, 16) == pytest.approx(0.164, abs=1e-3)


def test_a_cell_below_the_pi_by_chance_is_a_tie_and_one_far_below_is_below(tmp_path):
    def td(outcomes):
        return {"outcome": outcomes}
    same = ["clean"] * 40 + ["tilted"] * 10
    agent = {"touchdowns": {"a": {"noisy": td(["tilted"] + same[1:])}, "b": {"noisy": td(["tilted"] * 10 + same[10:])}}}
    pi = {"touchdowns": {"a": {"noisy": td(same)}, "b": {"noisy": td(same)}}}
    f = tmp_path / "r.json"
    f.write_text(json.dumps({"results": {"run (seed ensemble)": agent, "pi": pi}}))
    out = subprocess.run([sys.executable, str(SCRIPT), str(f)], capture_output=True, text=True, check=True).stdout
    assert "| r.json | a noisy | 39 / 40 of 50 | 0 / 1 | 1.00 | tie |" in out
    assert "| r.json | b noisy | 30 / 40 of 50 | 0 / 10 | 0.00 | below |" in out
    assert "significantly above on 0, not distinguishable on 1, significantly below on 1" in out
    bad = subprocess.run([sys.executable, str(SCRIPT), str(tmp_path / "missing.json")], capture_output=True, text=True)
    assert bad.returncode != 0 and "not a readable results JSON" in bad.stderr
