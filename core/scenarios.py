"""Evaluation scenarios from any registered platform motion, on the CLI and in TOML.

A scenario is a platform-motion component plus its config table (and a display name), with
optional per-scenario ``[vehicle]`` tables (a different true body, latency, wind, ...).

CLI (``--scenarios``): a comma-separated list of
  - a name of the case's scenarios (``static``, ``rpm0.4`` ... ``eight``), or ``rpmSPEED``;
  - a scenario defined in the run file's ``[[eval.scenarios]]``;
  - a registered motion with its defaults (``circle``) or with parameters
    ``MOTION:KEY=VALUE[:KEY=VALUE...]`` (``circle:radius_m=1.5:speed_m_s=0.5``); values are
    TOML scalars (numbers, true/false, quoted or bare strings); a dotted key fills a sub-table
    (``ship:horizontal=rpm:horizontal_config.speed_m_s=1.2``).

TOML::

    [[eval.scenarios]]
    name = "wide-circle"          # display name (results are keyed by it)
    motion = "circle"             # a registered platform motion
    radius_m = 1.5                # the motion's own keys
    [eval.scenarios.vehicle.true_body.scale]   # optional: conditions of this scenario only
    mass_kg = 1.2

An entry with only ``name`` refers to a built-in scenario (``{name = "rpm1.6"}``).
"""

from __future__ import annotations

import tomllib
from typing import Any

from .case import Scenario, TrainingCase
from .errors import ConfigError

__all__ = ["parse_scenario_list", "resolve_scenario", "scenario_from_table", "motion_config",
           "apply_vehicle_tables", "parse_component", "parse_pairs"]


def _scalar(text: str, where: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        if text and all(c.isalnum() or c in "-_." for c in text):
            return text  # a bare word: a string
        raise ConfigError(f"{where}: value {text!r} is not a number, true/false or string") from None


def parse_pairs(pairs: list[str], where: str, example: str) -> dict[str, Any]:
    """``KEY=VALUE`` items as a table; a dotted key fills a sub-table (``horizontal_config.speed_m_s=1.2``)."""
    params: dict[str, Any] = {}
    for pair in pairs:
        key, eq, value = pair.partition("=")
        key = key.strip()
        if not eq or not key or any(not part for part in key.split(".")):
            raise ConfigError(f"{where}: '{pair}' must be KEY=VALUE (e.g. {example})")
        *parents, leaf = key.split(".")
        node = params
        for part in parents:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(f"{where}: '{part}' is given both as a value and as a table")
        if leaf in node:
            raise ConfigError(f"{where}: '{key}' is given twice")
        node[leaf] = _scalar(value.strip(), f"{where}, {key}")
    return params


def parse_component(text: str, where: str) -> tuple[str, dict[str, Any]]:
    """``NAME`` or ``NAME:KEY=VALUE,KEY=VALUE`` (``:`` also separates pairs, as in --scenarios)."""
    name, colon, rest = text.partition(":")
    name = name.strip()
    if not name:
        raise ConfigError(f"{where}: '{text}' needs a component name before ':' (e.g. ship:sea_state=4)")
    if not colon:
        return name, {}
    pairs = [p for p in rest.replace(":", ",").split(",")]
    return name, parse_pairs(pairs, f"{where} '{text}'", f"{name}:key=value,key=value")


def motion_config(registry: Any, motion: str, params: dict[str, Any], where: str) -> Any:
    """Validate ``params`` against the motion's config dataclass (one-line errors)."""
    from .tables import from_dict

    comp = registry.get("platform_motion", motion)
    try:
        return from_dict(comp.config_type, params, motion)
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def resolve_scenario(registry: Any, case: TrainingCase, item: str,
                     defined: dict[str, Scenario] | None = None) -> Scenario:
    """One ``--scenarios`` item as a validated :class:`Scenario`."""
    item = item.strip()
    if not item:
        raise ConfigError("empty scenario name in --scenarios (use commas only between names)")
    if defined and item in defined:
        return defined[item]
    if ":" in item:
        motion, *pairs = item.split(":")
        params = parse_pairs(pairs, f"scenario '{item}'", f"{motion}:radius_m=1.5:speed_m_s=0.5")
        _check_motion(registry, motion, item, case, defined)
        motion_config(registry, motion, params, f"scenario '{item}'")
        return Scenario(item, motion, tuple(params.items()))
    try:
        return case.scenario(item)
    except ConfigError:
        pass
    _check_motion(registry, item, item, case, defined)
    motion_config(registry, item, {}, f"scenario '{item}'")
    return Scenario(item, item)


def _check_motion(registry: Any, motion: str, item: str, case: TrainingCase,
                  defined: dict[str, Scenario] | None) -> None:
    motions = registry.names("platform_motion")
    if motion not in motions:
        named = [s.name for s in case.scenarios] + sorted(defined or {})
        raise ConfigError(f"unknown scenario '{item}' (scenarios: {', '.join(named)}, or rpmSPEED; "
                          f"platform motions: {', '.join(motions)}, as MOTION or MOTION:KEY=VALUE)")


def parse_scenario_list(registry: Any, case: TrainingCase, text: str | None,
                        defined: dict[str, Scenario] | None = None) -> list[Scenario] | None:
    """A ``--scenarios`` value as scenarios (None: not given)."""
    if text is None:
        return None
    items = [s for s in text.split(",")]
    out = [resolve_scenario(registry, case, s, defined) for s in items]
    names = [s.name for s in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ConfigError(f"scenario '{dup[0]}' is listed twice in --scenarios")
    return out


def scenario_from_table(registry: Any, case: TrainingCase, table: Any, index: int) -> Scenario:
    """One ``[[eval.scenarios]]`` entry as a validated :class:`Scenario`."""
    where = f"eval.scenarios[{index}]"
    if not isinstance(table, dict):
        raise ConfigError(f"{where} must be a table with name, motion and the motion's keys, got {table!r}")
    name = table.get("name")
    if not isinstance(name, str) or not name:
        raise ConfigError(f"{where}: name must be a non-empty string (the scenario's display name)")
    motion = table.get("motion")
    vehicle = table.get("vehicle", {})
    noise = table.get("noise", {})
    start = table.get("start_height_m")
    if start is not None and not (isinstance(start, (int, float)) and not isinstance(start, bool)
                                  and case.h_min_eval_m < start <= 100.0):
        raise ConfigError(f"{where} ('{name}'): start_height_m = {start!r} must be a height in m above the "
                          f"case's h_min_eval_m ({case.h_min_eval_m:g} m) and at most 100")
    if motion is None:
        extra = sorted(set(table) - {"name", "vehicle", "noise", "start_height_m"})
        if extra:
            raise ConfigError(f"{where} ('{name}'): key '{extra[0]}' needs motion = NAME "
                              f"(platform motions: {', '.join(registry.names('platform_motion'))})")
        base = resolve_scenario(registry, case, name)
        params: dict[str, Any] = base.motion_config
        motion = base.motion
    else:
        if not isinstance(motion, str):
            raise ConfigError(f"{where}: motion must be a platform-motion name, got {motion!r}")
        if motion not in registry.names("platform_motion"):
            raise ConfigError(f"{where} ('{name}'): unknown platform motion '{motion}' "
                              f"(platform motions: {', '.join(registry.names('platform_motion'))})")
        params = {k: v for k, v in table.items() if k not in ("name", "motion", "vehicle", "noise", "start_height_m")}
        motion_config(registry, motion, params, f"{where} ('{name}')")
    if not isinstance(vehicle, dict):
        raise ConfigError(f"{where}: vehicle must be a table of [vehicle] sub-tables (observer, true_body, ...)")
    from .noise import check_observer_table, parse_table

    check_observer_table(vehicle.get("observer"), f"{where} ('{name}') [vehicle.observer]")
    spec, levels = parse_table(noise, f"{where}.noise")
    if spec is not None:
        raise ConfigError(f"{where}.noise.levels: the levels flown are the evaluation's ([eval.noise] levels or "
                          f"--noise); a scenario only gives levels its own values ([{where}.noise.NAME])")
    return Scenario(name, motion, tuple(params.items()), tuple(vehicle.items()), levels,
                    None if start is None else float(start))


def apply_vehicle_tables(vehicle: Any, tables: tuple[tuple[str, Any], ...], where: str) -> Any:
    """A :class:`landing.vehicle.simulated.VehicleConfig` with a scenario's ``[vehicle]`` tables merged over it."""
    if not tables:
        return vehicle
    from .tables import deep_merge, from_dict, to_dict

    base = to_dict(vehicle)
    for key, table in sorted(tables, key=lambda kv: kv[0] != "body"):  # the body before its true_body
        if key in ("body", "true_body") and isinstance(table, dict) and "preset" in table:
            base[key] = table  # another airframe: its preset replaces the run's body, not merged into it
            if key == "body":
                base["true_body"] = None  # ... and the physics flies it too, unless the scenario says otherwise
        elif isinstance(table, dict) and isinstance(base.get(key), dict):
            base[key] = deep_merge(base[key], table)
        else:
            base[key] = table
    base = _drop_none(base)
    return from_dict(type(vehicle), base, f"{where}.vehicle")


def _drop_none(d: Any) -> Any:
    if isinstance(d, dict):
        return {k: _drop_none(v) for k, v in d.items() if v is not None}
    return d
