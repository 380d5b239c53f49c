"""Property test: a damaged run folder gives a result or one line on stderr with exit 1.

A tiny finished run is made once; each example copies it, damages one artifact a command reads
(config.toml, summary.json, progress.json, episodes.csv, a seed's npz tables or JSON
metadata: truncated, overwritten with bytes, valid JSON of the wrong shape, a value of the wrong
type) and runs a command that reads it: ``landing eval`` (one trial), ``landing run --resume``,
``landing train --resume``, or the report's reader.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import landing.runs as runlib
from landing import LandingError
from landing.cli.main import main
from landing.registry import build_registry
from landing.runs.config import load_run_config

TINY = {"train": {"success_needed": 2, "success_window": 3, "max_episodes_per_step": 4},
        "eval": {"trials": 1, "batch": 1, "noise": "none"}, "seeds": 1, "validation_trials": 1}
REGISTRY = build_registry()
FILES = ["config.toml", "summary.json", "progress.json", "episodes.csv", "seed_0.npz", "seed_0.json"]


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("run") / "run"
    reg = build_registry()
    runlib.run(reg, load_run_config(reg, TINY, {}, {}), out)
    return out


JUNK_JSON = st.one_of(st.none(), st.booleans(), st.integers(-3, 10 ** 12), st.text(max_size=5),
                      st.lists(st.integers(), max_size=3), st.just({}), st.just({"x": [1, "a"]}))


@st.composite
def damage(draw: st.DrawFn) -> tuple[str, str, object]:
    name = draw(st.sampled_from(FILES))
    how = draw(st.sampled_from(["truncate", "bytes", "json-shape", "json-value", "npz-arrays"]))
    return name, how, draw(st.data())


def _apply(path: Path, how: str, data: st.DataObject) -> None:
    raw = path.read_bytes()
    if how == "truncate":
        path.write_bytes(raw[: data.draw(st.integers(0, max(len(raw) - 1, 0)))])
    elif how == "bytes":
        path.write_bytes(data.draw(st.binary(max_size=64)))
    elif how == "json-shape" and path.suffix == ".json":
        path.write_text(json.dumps(data.draw(JUNK_JSON)))
    elif how == "json-value" and path.suffix == ".json":
        doc = json.loads(raw)
        if isinstance(doc, dict) and doc:
            doc[data.draw(st.sampled_from(sorted(doc)))] = data.draw(JUNK_JSON)
        path.write_text(json.dumps(doc))
    elif how == "npz-arrays" and path.suffix == ".npz":
        with np.load(path) as z:
            arrays = dict(z)
        key = data.draw(st.sampled_from(sorted(arrays)))
        arrays[key] = data.draw(st.sampled_from([np.zeros(3), np.array(["a"]), np.full_like(arrays[key], np.nan),
                                                 arrays[key].astype(np.int8)]))
        np.savez(path, **arrays)
    else:  # the other kinds do not apply to this file: truncate to half
        path.write_bytes(raw[: len(raw) // 2])


COMMANDS = {
    "eval": lambda rd: ["eval", str(rd), "--trials", "1", "--scenarios", "static", "--noise", "none", "-q"],
    "run-resume": lambda rd: ["run", "--resume", str(rd), "-q"],
    "train-resume": lambda rd: ["train", "--resume", str(rd), "-q"],
}


@settings(max_examples=80, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(damage(), st.sampled_from(sorted(COMMANDS) + ["report-reader"]))
def test_damaged_run_folder_gives_a_result_or_one_line(finished_run, tmp_path_factory, capsys, hurt, command):
    name, how, data = hurt
    rd = tmp_path_factory.mktemp("damaged") / "run"
    shutil.copytree(finished_run, rd)
    _apply(rd / name, how, data)
    if command == "report-reader":
        from landing.runs.report import load_run

        try:
            load_run(build_registry(), rd)
        except LandingError as exc:
            assert "\n" not in str(exc)
        return
    capsys.readouterr()
    code = 0
    try:
        main(COMMANDS[command](rd), registry=REGISTRY)
    except SystemExit as exc:
        code = exc.code
    _, err = capsys.readouterr()
    if code != 0:
        assert code == 1 and err.count("\n") == 1 and err.startswith("error: "), (name, how, command, err)


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_the_undamaged_run_folder_works_with_every_command(finished_run, tmp_path, capsys, command):
    rd = tmp_path / "run"
    shutil.copytree(finished_run, rd)
    main(COMMANDS[command](rd))  # no SystemExit: exit 0
    out = capsys.readouterr()
    assert ("success rate" in out.out) if command == "eval" else ("nothing was changed" in out.err or
                                                                  "seed 0" in out.out)


def test_regression_json_of_the_wrong_shape_is_one_line(finished_run, tmp_path, capsys):
    rd = tmp_path / "run"
    shutil.copytree(finished_run, rd)
    (rd / "summary.json").write_text("null")  # was AttributeError: 'NoneType' object has no attribute 'get'
    with pytest.raises(SystemExit) as exc:
        main(COMMANDS["eval"](rd))
    err = capsys.readouterr().err
    assert exc.value.code == 1 and "summary.json is damaged: a JSON object was expected" in err
    shutil.copy(finished_run / "summary.json", rd / "summary.json")
    (rd / "seed_0.json").write_text("[1, 2]")
    with pytest.raises(SystemExit) as exc:
        main(COMMANDS["eval"](rd))
    assert exc.value.code == 1 and "seed_0.json is damaged" in capsys.readouterr().err


def test_atomic_writes_leave_the_old_file_when_the_block_fails(tmp_path):
    from landing.artifacts import atomic_open, atomic_write_npz

    path = tmp_path / "tables.npz"
    atomic_write_npz(path, a=np.arange(3))
    with pytest.raises(RuntimeError):
        with atomic_open(path, "wb") as fh:
            fh.write(b"half a file")
            raise RuntimeError("killed mid-write")
    with np.load(path, allow_pickle=False) as data:  # the old content, whole
        assert data["a"].tolist() == [0, 1, 2]
    assert [p.name for p in tmp_path.iterdir()] == ["tables.npz"]  # no temporary file left behind
