"""Property test: any run file gives a valid config or one line on stderr with exit code 1.

The run files are generated from the config schema itself: every top-level key of the run file
(``landing.config.TOP_KEYS``), every registered component's config dataclass under its slot
(``[sim.mujoco]``, ``[agent.dq]``, ...), and the dataclasses behind ``[train]``, ``[eval]``,
``[vehicle]`` and ``[case_overrides]`` (from ``RunConfig``'s and ``TrainingCase``'s annotations),
recursively. A table or key added to the schema is fuzzed without touching this file. Each
document is then mutated: wrong types, wrong array lengths, a scalar for a table and a table
for a scalar, NaN / inf / huge / negative / zero, unknown keys at every depth. The oracle is
the CLI entry a user runs, ``landing run --config FILE --dry-run`` (resolve and check, no
simulation): exit 0 and a config that reloads to itself, or exit 1 and exactly one stderr line
that names the offending key. Any other exception is a traceback: the test fails with it.
"""

from __future__ import annotations

import dataclasses
import datetime
import enum
import json
import math
import types
import typing
from typing import Any

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from landing.case import PRESETS, TrainingCase
from landing.cli.main import main
from landing.registry import build_registry
from landing import config as config_mod  # the flat path: TOP_KEYS (runs.config) and MAX_TOML_BYTES (tables)

REGISTRY = build_registry()
HINTS = typing.get_type_hints(config_mod.RunConfig)
UNKNOWN = "zz_not_a_key"
FUZZ = settings(max_examples=300, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


# ------------------------------------------------------------------------ the schema, walked
class Slot:
    """A component slot: a table holding one table per registered component name."""

    def __init__(self, components: dict[str, type]) -> None:
        self.components = components


def top_schema() -> dict[str, Any]:
    """Run-file key -> type: a dataclass, a Slot, or a scalar type."""
    out: dict[str, Any] = {}
    for key in sorted(config_mod.TOP_KEYS):
        if key in config_mod.SLOTS:
            kind = config_mod.SLOTS[key]
            out[key] = Slot({n: c.config_type for n, c in REGISTRY.components.get(kind, {}).items()})
        elif key == "case_overrides":
            out[key] = TrainingCase
        elif key == "case":
            out[key] = str
        else:
            out[key] = HINTS.get(key, Any)
    return out


def fields_of(tp: type) -> dict[str, Any]:
    hints = typing.get_type_hints(tp)
    return {f.name: hints[f.name] for f in dataclasses.fields(tp) if f.init}


def _no_none(d: Any) -> Any:
    if isinstance(d, dict):
        return {k: _no_none(v) for k, v in d.items() if v is not None}
    return d


def default_of(tp: type) -> Any:
    """The dataclass's defaults as TOML values (TOML has no null: unset optional keys are left out)."""
    return _no_none(config_mod.to_dict(tp()))


def tables(schema: Any, path: tuple[str, ...] = ()) -> list[tuple[tuple[str, ...], Any]]:
    """Every table path of the schema (the root included) with its type."""
    out = [(path, schema)]
    items: dict[str, Any]
    if isinstance(schema, dict):
        items = schema
    elif isinstance(schema, Slot):
        items = schema.components
    elif dataclasses.is_dataclass(schema):
        items = fields_of(schema)
    else:
        return out
    for key, sub in items.items():
        if isinstance(sub, (dict, Slot)) or dataclasses.is_dataclass(sub):
            out += tables(sub, path + (key,))
    return out


def leaves(schema: Any, path: tuple[str, ...] = ()) -> list[tuple[tuple[str, ...], Any]]:
    """Every scalar / array key of the schema with its type annotation."""
    out = []
    for tpath, tp in tables(schema):
        if dataclasses.is_dataclass(tp):
            items = fields_of(tp)
        elif isinstance(tp, dict):
            items = tp
        else:
            continue
        for key, sub in items.items():
            if not (isinstance(sub, (dict, Slot)) or dataclasses.is_dataclass(sub)):
                out.append((tpath + (key,), sub))
    return out


SCHEMA = top_schema()
TABLES = tables(SCHEMA)
LEAVES = leaves(SCHEMA)


def test_the_schema_walk_reaches_every_component_and_table():
    table_paths = {".".join(p) for p, _ in TABLES}
    for slot, kind in config_mod.SLOTS.items():
        for name in REGISTRY.names(kind):
            assert f"{slot}.{name}" in table_paths
    for key in ("train", "eval", "vehicle", "vehicle.flight", "vehicle.observer", "case_overrides",
                "case_overrides.weights"):
        assert key in table_paths
    leaf_paths = {".".join(p) for p, _ in LEAVES}
    assert {"seed", "case", "train.success_needed", "case_overrides.eval_speeds_m_s", "sim.mujoco.integrator",
            "agent.dq.gamma"} <= leaf_paths


# ------------------------------------------------------------------------ values
def _elem(tp: Any) -> Any:
    args = typing.get_args(tp)
    return args[0] if args else Any


def _is_tuple(tp: Any) -> bool:
    return typing.get_origin(tp) is tuple


def _strip_optional(tp: Any) -> Any:
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return args[0] if args else Any
    return tp


EXTREME_FLOATS = [0.0, -0.0, -1.0, 1e-300, -1e-300, 1e300, -1e300, math.inf, -math.inf, math.nan, 5e-324]
EXTREME_INTS = [0, -1, 1, 2, -(2 ** 63), 2 ** 63 - 1, 10 ** 9]
junk = st.one_of(
    st.sampled_from(EXTREME_FLOATS), st.sampled_from(EXTREME_INTS), st.booleans(),
    st.text(alphabet="abcz_-. /é", max_size=8), st.just(""),
    st.lists(st.one_of(st.integers(-3, 3), st.floats(allow_nan=True), st.text(max_size=2)), max_size=5),
    st.just({}), st.just({"x": 1}), st.just(datetime.datetime(1979, 5, 27, 7, 32)),
    st.floats(allow_nan=True, allow_infinity=True), st.integers(-(2 ** 63), 2 ** 63 - 1),
)


def near(tp: Any, default: Any) -> st.SearchStrategy[Any]:
    """A value of the right type, near the default or at an edge of its range."""
    tp = _strip_optional(tp)
    if tp is bool:
        return st.booleans()
    if tp is int:
        return st.one_of(st.sampled_from(EXTREME_INTS), st.integers(-5, 5),
                         st.integers(0, 3 * abs(default) + 3) if isinstance(default, int) else st.integers())
    if tp is float:
        base = float(default) if isinstance(default, (int, float)) else 1.0
        return st.one_of(st.sampled_from(EXTREME_FLOATS), st.floats(-1e6, 1e6),
                         st.floats(0.0, 4.0).map(lambda f: base * f))
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        return st.one_of(st.sampled_from([m.value for m in tp]), st.text(max_size=5))
    if _is_tuple(tp):
        n = len(default) if isinstance(default, (list, tuple)) else 3
        elem = _elem(tp)
        d0 = default[0] if isinstance(default, (list, tuple)) and default else (1.0 if elem is float else 1)
        return st.lists(near(elem, d0), min_size=0, max_size=n + 2)
    if tp is str:
        return st.one_of(st.sampled_from(sorted(PRESETS)), st.text(alphabet="abc-1.", max_size=6))
    return junk


# ------------------------------------------------------------------------ documents
def _get_schema(path: tuple[str, ...]) -> Any:
    for p, tp in TABLES:
        if p == path:
            return tp
    return None


@st.composite
def documents(draw: st.DrawFn) -> tuple[dict[str, Any], list[str]]:
    """A run document: a valid base from the schema's defaults, then 0-3 mutations.

    Returns the document and the dotted paths that were mutated (empty: the base only)."""
    doc: dict[str, Any] = {}
    for key, tp in SCHEMA.items():
        if not draw(st.booleans()):
            continue
        if isinstance(tp, Slot):
            if tp.components:
                name = draw(st.sampled_from(sorted(tp.components)))
                doc[key] = {name: _subset(draw, tp.components[name])}
        elif dataclasses.is_dataclass(tp):
            doc[key] = _subset(draw, tp)
        elif key == "case":
            doc[key] = draw(st.sampled_from(sorted(PRESETS)))
    if draw(st.integers(0, 3)) == 0:
        doc.setdefault("eval", {})["scenarios"] = draw(st.lists(scenario_tables(), min_size=1, max_size=3))
    mutated = ["eval.scenarios"] if "scenarios" in doc.get("eval", {}) else []  # its entries are drawn freely
    for _ in range(draw(st.integers(0, 3))):
        kind = draw(st.sampled_from(["leaf", "leaf", "leaf", "unknown", "table-scalar", "length"]))
        if kind == "leaf" or kind == "length":
            candidates = [(p, tp) for p, tp in LEAVES if kind == "leaf" or _is_tuple(_strip_optional(tp))]
            path, tp = draw(st.sampled_from(candidates))
            default = _default_at(path)
            value = draw(st.one_of(near(tp, default), junk) if kind == "leaf" else near(tp, default))
        elif kind == "unknown":
            tpath, _ = draw(st.sampled_from(TABLES))
            path, value = tpath + (UNKNOWN,), draw(st.one_of(junk, st.just({})))
        else:
            tpath, _ = draw(st.sampled_from([t for t in TABLES if t[0]]))
            path, value = tpath, draw(junk.filter(lambda v: not isinstance(v, dict)))
        if _set(doc, path, value):
            mutated.append(".".join(path))
    return doc, mutated


TOP_TYPES = {tp for tp in SCHEMA.values() if isinstance(tp, type) and dataclasses.is_dataclass(tp)}


MOTIONS = {n: c.config_type for n, c in REGISTRY.components.get("platform_motion", {}).items()}
VEHICLE_TABLES = {k: tp for k, tp in fields_of(HINTS["vehicle"]).items()
                  if isinstance(tp, type) and dataclasses.is_dataclass(tp)}


@st.composite
def scenario_tables(draw: st.DrawFn) -> dict[str, Any]:
    """One ``[[eval.scenarios]]`` entry from the registry's motions and [vehicle]'s sub-tables,
    a key of which may be set to any value."""
    motion = draw(st.sampled_from(sorted(MOTIONS)))
    table: dict[str, Any] = {"name": draw(st.sampled_from(["a", "b", "static", "rpm0.4", ""])), "motion": motion,
                             **_subset(draw, MOTIONS[motion])}
    if VEHICLE_TABLES and draw(st.booleans()):
        key = draw(st.sampled_from(sorted(VEHICLE_TABLES)))
        table["vehicle"] = {key: _subset(draw, VEHICLE_TABLES[key])}
    if draw(st.booleans()):
        fields = {**fields_of(MOTIONS[motion]), "name": str, "motion": str}
        key = draw(st.sampled_from(sorted(fields)))
        table[key] = draw(st.one_of(near(fields[key], table.get(key)), junk))
    return table


def _subset(draw: st.DrawFn, tp: type) -> dict[str, Any]:
    # a nested table whose type is also a top-level table ([eval] holds a VehicleConfig the
    # loader fills from [vehicle]) is configured there only: the valid base leaves it out
    hints = fields_of(tp)
    full = {k: v for k, v in default_of(tp).items() if hints[k] not in TOP_TYPES}
    keys = draw(st.lists(st.sampled_from(sorted(full)), unique=True)) if full else []
    return {k: full[k] for k in keys if full[k] is not None}


def _default_at(path: tuple[str, ...]) -> Any:
    parent = _get_schema(path[:-1])
    if parent is not None and dataclasses.is_dataclass(parent):
        try:
            return default_of(parent).get(path[-1])
        except Exception:  # noqa: BLE001 - a dataclass without defaults: no hint
            return None
    return None


def _set(doc: dict[str, Any], path: tuple[str, ...], value: Any) -> bool:
    node = doc
    for key in path[:-1]:
        nxt = node.get(key)
        if not isinstance(nxt, dict):
            nxt = {}
            node[key] = nxt
        node = nxt
    node[path[-1]] = value
    return True


def toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else "-inf" if v == -math.inf else repr(v))
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, datetime.datetime):
        return v.isoformat()
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(str(k))} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def toml_doc(doc: dict[str, Any]) -> str:
    return "".join(f"{k} = {toml_value(v)}\n" for k, v in doc.items())


# ------------------------------------------------------------------------ the oracle
def run_cli(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """``landing ARGS`` in this process; returns (exit code, stdout, stderr). A traceback raises."""
    capsys.readouterr()
    code = 0
    try:
        main(args, registry=REGISTRY)
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    out, err = capsys.readouterr()
    return code, out, err


def check_outcome(code: int, out: str, err: str, mutated: list[str] = ()) -> None:
    if code == 0:
        return
    lines = err.strip("\n").split("\n")
    assert code == 1, (code, err)
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    if len(mutated) == 1:
        # the message names the mutated key, a table it is in, or a sibling it is checked against
        path = mutated[0].split(".")
        names = set(path) | {p.rstrip("s") for p in path} | set(_siblings(tuple(path)))
        assert any(n in lines[0] for n in names) or "TOML" in lines[0], (mutated, lines[0])


def _siblings(path: tuple[str, ...]) -> list[str]:
    parent = _get_schema(path[:-1])
    if parent is None:
        return [path[-2]] if len(path) > 1 else []
    if isinstance(parent, Slot):
        return list(parent.components) + [path[-2]]
    if dataclasses.is_dataclass(parent):
        return list(fields_of(parent)) + ([path[-2]] if len(path) > 1 else [])
    return list(parent)


@FUZZ
@given(documents())
# found by this test: a deck below the ground in a scenario of the file; the error names the scenario
@example(({"eval": {"scenarios": [{"name": "a", "motion": "ship", "base_height_m": 0.0}]}}, ["eval.scenarios"]))
def test_any_run_file_is_a_valid_config_or_one_line_error(tmp_path_factory, capsys, sample):
    doc, mutated = sample
    path = tmp_path_factory.mktemp("fuzz") / "run.toml"
    path.write_text(toml_doc(doc), encoding="utf-8")
    code, out, err = run_cli(["run", "--config", str(path), "--dry-run"], capsys)
    check_outcome(code, out, err, mutated)
    if code == 0:  # a valid config: what the run folder records reloads to the same config
        again = path.with_name("resolved.toml")
        again.write_text(out, encoding="utf-8")
        code2, out2, err2 = run_cli(["run", "--config", str(again), "--dry-run"], capsys)
        assert code2 == 0, err2
        assert out2 == out


# ------------------------------------------------------------------------ whole files
@settings(max_examples=60, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(st.one_of(st.binary(max_size=300),
                 st.builds(lambda t, enc: t.encode(enc, errors="replace"),
                           st.text(alphabet="[]=\"'.#é\u00fc\u4e2d abc0123\n", max_size=80),
                           st.sampled_from(["latin-1", "utf-16", "cp1252", "utf-8"]))))
def test_any_bytes_as_a_run_file_give_a_config_or_one_line(tmp_path_factory, capsys, raw):
    path = tmp_path_factory.mktemp("bytes") / "run.toml"
    path.write_bytes(raw)
    code, out, err = run_cli(["run", "--config", str(path), "--dry-run"], capsys)
    check_outcome(code, out, err)


@pytest.mark.parametrize("content, message", [
    ("case = \"simulation-rpm1.6\"  # caf\u00e9\n".encode("latin-1"), "is not UTF-8 text"),
    ("seed = 1\n".encode("utf-16"), "is not UTF-8 text"),
    (b"", None),  # empty: every default
    (b"\x00\x01\x02binary\xff", "is not UTF-8 text"),
    (b"[train\n", "is not valid TOML"),
])
def test_regression_file_encodings(tmp_path, capsys, content, message):
    path = tmp_path / "run.toml"
    path.write_bytes(content)
    code, out, err = run_cli(["run", "--config", str(path), "--dry-run"], capsys)
    if message is None:
        assert code == 0 and 'case = "simulation-rpm1.6"' in out
    else:
        assert code == 1 and err.count("\n") == 1 and message in err, err


def test_regression_huge_file_and_folder_are_one_line(tmp_path, capsys):
    huge = tmp_path / "huge.toml"
    with open(huge, "wb") as fh:  # sparse: no disk or time spent
        fh.truncate(config_mod.MAX_TOML_BYTES + 1)
    code, _, err = run_cli(["run", "--config", str(huge), "--dry-run"], capsys)
    assert code == 1 and "MB; a run file is at most" in err and err.count("\n") == 1
    big_array = tmp_path / "big.toml"
    big_array.write_text("[case_overrides]\neval_speeds_m_s = [" + ", ".join(["0.5"] * 200_000) + "]\n")
    code, _, err = run_cli(["run", "--config", str(big_array), "--dry-run"], capsys)
    assert code == 1 and "a list of at most 100 speeds" in err and err.count("\n") == 1  # was minutes of work
    code, _, err = run_cli(["run", "--config", str(tmp_path), "--dry-run"], capsys)
    assert code == 1 and err.count("\n") == 1 and str(tmp_path) in err


@pytest.mark.parametrize("toml, message", [
    ("[agent]\ndq = 3\n", "[agent.dq] must be a table"),
    ("train = 5\n", "[train] must be a table"),
    ("case_overrides = 1979-05-27T07:32:00\n", "[case_overrides] must be a table"),
    ("[case_overrides]\nweights = 2\n", "case_overrides.weights] must be a table"),
    ("[vehicle]\nflight = \"x\"\n", "vehicle.flight must be a table"),
    ("[case_overrides]\nv_mp_m_s = 1e-6\n", "platform's acceleration"),  # was ZeroDivisionError
    ("[case_overrides]\nk_man = 1e-6\n", "agent frequency f_ag"),  # was ZeroDivisionError
    ("[case_overrides]\nr_mp_m = 1e6\n", "platform's acceleration"),  # was ZeroDivisionError
    ("[case_overrides]\nplatform_size_m = 5e-324\n", "platform_size_m"),  # was math domain error
    ("[case_overrides]\nsigma = 0.999999\n", "curriculum has 0..30 steps"),
    ("[case_overrides]\nn_theta = 1000000000000\n", "n_theta"),  # was a numpy size error
    ("[vehicle]\nsensing_rate_hz = 0.0\n", "sensing_rate_hz"),  # was ZeroDivisionError
    ("[vehicle]\ntimestep_s = 5e-324\n", "timestep_s"),  # was OverflowError
    ("[controller.pi]\nouter_rate_hz = 5e-324\n", "outer_rate_hz"),  # was OverflowError
    ("[controller.pi]\nreference_mass_kg = 0.0\n", "reference_mass_kg"),  # was ZeroDivisionError
    ("[vehicle]\nsensing_rate_hz = 10.0\n", "agent frequency"),  # agent faster than its sensing
])
def test_regression_values_that_gave_tracebacks(tmp_path, capsys, toml, message):
    path = tmp_path / "run.toml"
    path.write_text(toml)
    code, _, err = run_cli(["run", "--config", str(path), "--dry-run"], capsys)
    assert code == 1 and err.count("\n") == 1 and message in err, err


def test_regression_wrong_length_array_is_rejected_not_accepted(capsys):
    from landing.types import VehicleParams

    with pytest.raises(config_mod.ConfigError, match=r"inertia_kg_m2 must be a list of 3 floats, got 2 values"):
        config_mod.from_dict(VehicleParams, {"inertia_kg_m2": [0.007, 0.007]})
    with pytest.raises(config_mod.ConfigError, match=r"collision_box_m must be a list of 3 floats, got 4 values"):
        config_mod.from_dict(VehicleParams, {"collision_box_m": [0.1, 0.1, 0.1, 0.1]})


def test_regression_renamed_case_reloads_from_the_run_folder(tmp_path, capsys):
    path = tmp_path / "run.toml"
    path.write_text('[case_overrides]\nname = "custom"\nv_mp_m_s = 1.2\n')
    code, out, err = run_cli(["run", "--config", str(path), "--dry-run"], capsys)
    assert code == 0, err
    path.write_text(out)  # what config.toml of the run folder holds
    code, out2, err = run_cli(["run", "--config", str(path), "--dry-run"], capsys)
    assert code == 0 and out2 == out and 'name = "custom"' in out and "v_mp_m_s = 1.2" in out, err
