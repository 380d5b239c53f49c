"""The cross-simulator matrix: the same controllers and saved agents evaluated on several simulators.

Only rigid-body physics differs between the columns: the flight-controller emulation,
observer, touchdown test and loop are the core's. The spread (max - min over simulators) of a
row is what the matrix is for.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, Callable

from . import run as runlib
from .config import load_run_config, overlay_conditions
from .errors import ConfigError

__all__ = ["matrix"]


def matrix(registry: Any, controllers: list[str], agents: list[Path], sims: list[str], trials: int,
           noise: str = "none", case_name: str | None = None, scenarios: str | None = None,
           on_batch: Callable[[str, str, int], None] | None = None,
           conditions: dict[str, Any] | None = None) -> dict[str, Any]:
    """Evaluate every controller and agent on every simulator; returns rows with per-simulator
    success rates and their spread.

    ``scenarios`` is a ``--scenarios`` value (None: each entry's run scenarios);
    ``conditions`` a parsed conditions file (``[vehicle...]``, ``[eval...]`` tables) laid over
    every entry's config.
    """
    for s in sims:
        registry.get("simulator", s)  # unknown names fail before any work
    entries: list[tuple[str, Callable[[tuple[str, Any], Any], dict[str, Any]], Any]] = []
    case = None
    for run_dir in agents:
        cfg, disc, agent, seed = runlib.load_agent(registry, Path(run_dir))
        if conditions is not None:
            cfg = overlay_conditions(registry, cfg, conditions)
        case = cfg.case

        def agent_eval(sim: tuple[str, Any], ev: Any, cfg=cfg, disc=disc, agent=agent, seed=seed) -> dict[str, Any]:
            return runlib.evaluate_agent(registry, cfg, disc, agent, scen_of[id(cfg)], ev,
                                         cfg.seed + runlib.EVAL_SEED_OFFSET, sim=sim, on_batch=on_batch)

        entries.append((f"{Path(run_dir).name} (seed {seed})", agent_eval, cfg))
    for name in controllers:
        cfg = load_run_config(registry, {}, {"controller": name},
                              {"case": case.name if case else case_name})
        if conditions is not None:
            cfg = overlay_conditions(registry, cfg, conditions)
        case = cfg.case

        def ctrl_eval(sim: tuple[str, Any], ev: Any, cfg=cfg, name=name) -> dict[str, Any]:
            return runlib.evaluate_controller(registry, cfg, name, cfg.component("controller")[1], scen_of[id(cfg)],
                                              ev, cfg.seed + runlib.EVAL_SEED_OFFSET, sim=sim, on_batch=on_batch)

        entries.append((name, ctrl_eval, cfg))
    if case is None:
        raise ConfigError("nothing to evaluate: give controllers and/or agent run folders")
    scen_of = {id(cfg): runlib.check_scenarios(registry, cfg, scenarios) for _, _, cfg in entries}
    rows: dict[str, dict[str, Any]] = {}
    for label, fn, cfg in entries:
        names = [sc.name for sc in scen_of[id(cfg)]]
        ev = dataclasses.replace(cfg.eval, trials=trials, batch=min(cfg.eval.batch, trials), noise=noise)
        per_sim = {}
        for s in sims:
            res = fn((s, registry.get("simulator", s).config_type()), ev)
            per_sim[s] = res
        for scen in names:
            for level in ev.levels:
                rates = {s: per_sim[s]["success_rate"][scen][level] for s in sims}
                rows[f"{label} | {scen} | {level}"] = {
                    "controller": label, "scenario": scen, "noise": level, "success_rate": rates,
                    "spread": max(rates.values()) - min(rates.values()),
                    "metrics": {s: per_sim[s]["metrics"][scen][level] for s in sims}}
    return {"case": case.name, "simulators": sims, "trials": trials, "rows": rows, **runlib.provenance()}
