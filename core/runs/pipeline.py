"""``landing run`` as a library call: train, validate, pick or form the agent, evaluate.

:func:`run` = :func:`landing.runs.train_seeds.train` (K seeds: per seed in worker processes for the
robust method, side by side in one simulator batch for the paper's) -> :func:`validate_seeds`
(each seed on validation trials disjoint from the final evaluation; the replacement gate of the
ensemble methods may train new seeds) -> the run's agent (:func:`landing.runs.selection.final_agent`:
the best seed for ``paper``, the validated seeds' majority vote for ``robust``) ->
:func:`evaluate_agent` on the full protocol of METHOD.md 8.1, every seed's evaluation beside it.
Validation and evaluation cells run in the worker pool of :mod:`.cells` (same results as serial);
a killed run resumes with ``--resume``."""

from __future__ import annotations

import dataclasses
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..artifacts import RunDir, write_json
from ..case import Scenario
from ..errors import LandingWarning
from ..evaluation.seeds import evaluate_seeds, seed_statistics
from ..evaluation.trials import EvalConfig, diverged_note, evaluate
from ..learning.controller import agent_controller
from ..learning.methods import setpoint_law
from ..learning.training import SeedProgress
from ..locks import hold_folder
from ..noise import spec_of as noise_spec
from . import cells
from .config import RunConfig
from .factories import (
    EVAL_SEED_OFFSET,
    VALIDATION_SEED_OFFSET,
    body_resolver,
    conditions_json,
    load_agent,
    motion_factory,
    provenance,
    scenarios_of,
    simulator_factory,
)
from .selection import final_agent, replace_failing
from .train_seeds import PER_SEED_DIR, copy_tables, finished_summary, train

__all__ = ["beside_agent", "evaluate_agent", "evaluate_controller", "run", "validate"]


def _cell_tasks(scens: list[Scenario], ev: EvalConfig, *head: Any, tail: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """One task per cell: ``(*head, [scenario], single-level EvalConfig, *tail)``."""
    return [(*head, [s], dataclasses.replace(ev, noise=noise_spec(level), workers=1), *tail)
            for s in scens for level in ev.levels]


def _progress(on_batch: Callable[[str, str, int], None] | None,
              ev: EvalConfig) -> Callable[[tuple[Any, ...]], None] | None:
    """A finished task of :func:`_cell_tasks` (scenario list and EvalConfig at 3 and 4) as progress."""
    if on_batch is None:
        return None
    return lambda task: on_batch(task[3][0].name, task[4].levels[0], ev.trials)


def evaluate_agent(registry: Any, cfg: RunConfig, disc: Any, agent: Any, scenarios: list[str] | list[Scenario] | None,
                   ev: EvalConfig, seed: int, sim: tuple[str, Any] | None = None,
                   on_batch: Callable[[str, str, int], None] | None = None) -> dict[str, Any]:
    case = cfg.case
    scens = scenarios_of(registry, cfg, scenarios)
    if ev.workers > 1:
        tasks = _cell_tasks(scens, ev, cfg, disc, agent, tail=(seed, sim))
        return _warn_diverged(cells.merge_results(cells.map_cells(registry, ev.workers, evaluate_agent, tasks,
                                                                  _progress(on_batch, ev))), "the agent")
    law = setpoint_law(cfg)
    res = evaluate(lambda n, body=None: agent_controller(agent, disc, case, n, law),
                   simulator_factory(registry, cfg, case, sim), motion_factory(registry, case), case,
                   scens, ev, seed, cfg.body, on_batch, body_resolver(registry, cfg))
    return _warn_diverged({**res, "conditions": conditions_json(cfg)}, "the agent")


def beside_agent(controller_cfg: Any, cfg: RunConfig) -> Any:
    """A controller config flown beside the agent of ``cfg``: a ``vertical_law`` left unset
    becomes the agent's (``"flare"`` when the run's set-point law flares, else ``"paper"``), so
    a baseline descends as the agent it is compared with does; a ``landing_gate`` left unset
    likewise (on when the agent's law has the landing gate), a ``deck_approach_height_m``
    (the agent's deck approach) and a ``deck_tilt`` (the agent's deck-tilt bound, at its height)."""
    if not dataclasses.is_dataclass(controller_cfg):
        return controller_cfg
    names = {f.name for f in dataclasses.fields(controller_cfg)}
    law = setpoint_law(cfg)
    if "vertical_law" in names and controller_cfg.vertical_law is None:
        controller_cfg = dataclasses.replace(controller_cfg, vertical_law="flare" if law.flare else "paper")
    if "landing_gate" in names and controller_cfg.landing_gate is None:
        extra = {}
        if law.gated and "gate_approach_s" in names:
            mc = cfg.train.method_options
            extra = {"gate_approach_s": mc.gate_approach_s, "gate_filter_s": mc.gate_filter_s}
        controller_cfg = dataclasses.replace(controller_cfg, landing_gate=law.gated, **extra)
    if "deck_approach_height_m" in names and controller_cfg.deck_approach_height_m is None:
        controller_cfg = dataclasses.replace(controller_cfg, deck_approach_height_m=law.approach_height_m)
    if "deck_tilt" in names and controller_cfg.deck_tilt is None:
        extra = {"deck_tilt_height_m": law.deck_tilt_height_m} if law.bounds_deck_tilt and "deck_tilt_height_m" in names else {}
        controller_cfg = dataclasses.replace(controller_cfg, deck_tilt=law.bounds_deck_tilt, **extra)
    return controller_cfg


def evaluate_controller(registry: Any, cfg: RunConfig, name: str, controller_cfg: Any,
                        scenarios: list[str] | list[Scenario] | None, ev: EvalConfig, seed: int,
                        sim: tuple[str, Any] | None = None,
                        on_batch: Callable[[str, str, int], None] | None = None) -> dict[str, Any]:
    case = cfg.case
    scens = scenarios_of(registry, cfg, scenarios)
    if ev.workers > 1:
        tasks = _cell_tasks(scens, ev, cfg, name, controller_cfg, tail=(seed, sim))
        return _warn_diverged(cells.merge_results(cells.map_cells(registry, ev.workers, evaluate_controller, tasks,
                                                                  _progress(on_batch, ev))), name)
    comp = registry.get("controller", name)
    controller_cfg = beside_agent(controller_cfg, cfg)
    res = evaluate(lambda n, body=None: comp.build(controller_cfg, case=case, n_envs=n, vehicle=body or cfg.body),
                   simulator_factory(registry, cfg, case, sim), motion_factory(registry, case), case,
                   scens, ev, seed, cfg.body, on_batch, body_resolver(registry, cfg))
    return _warn_diverged({**res, "conditions": conditions_json(cfg)}, name)


def _warn_diverged(res: dict[str, Any], who: str) -> dict[str, Any]:
    """A LandingWarning when trials diverged (NaN physics: failed landings, counted under
    ``diverged``); in a worker it is left to the parent, which warns once for the merged cells."""
    note = diverged_note(res, who)
    if note is not None and not cells.in_worker():
        warnings.warn(note, LandingWarning, stacklevel=2)
    return res


def validate(registry: Any, cfg: RunConfig, out: Path,
             on_batch: Callable[[str, str, int], None] | None = None) -> dict[str, Any]:
    """Each seed on validation trials (every scenario, the evaluation's noise levels, trial
    draws disjoint from the final evaluation's); the best mean success is selected."""
    rd = RunDir(out)
    results = validate_seeds(registry, cfg, out, [cfg.seed + k for k in range(cfg.seeds)], on_batch)
    best = max(results, key=lambda s: (results[s]["mean"], -int(s)))
    out_data = {"trials": cfg.validation_trials, "seeds": results, "selected_seed": int(best),
                "validation_seed_offset": VALIDATION_SEED_OFFSET, **provenance()}
    write_json(rd.validation, out_data)
    return out_data


def validate_seeds(registry: Any, cfg: RunConfig, out: Path, seeds: list[int],
                   on_batch: Callable[[str, str, int], None] | None = None) -> dict[str, dict[str, Any]]:
    """``{seed: {"success_rate": {scenario: {level: rate}}, "mean": m}}`` for the seeds whose
    tables are in ``out`` (each seed on its own validation streams)."""
    # the paper's trial only: the selection reads success, the post-touchdown phase adds time
    ev = dataclasses.replace(cfg.eval, trials=cfg.validation_trials, batch=min(cfg.eval.batch, cfg.validation_trials),
                             touchdown=None)
    scenarios = cfg.eval_scenarios
    loaded = [load_agent(registry, out, seed) for seed in seeds]
    if ev.workers > 1:  # every seed's cells in one pool
        tasks = [t for seed, (_, disc, agent, _) in zip(seeds, loaded)
                 for t in _cell_tasks(scenarios, ev, cfg, disc, agent, tail=(seed + VALIDATION_SEED_OFFSET, None))]
        parts = cells.map_cells(registry, ev.workers, evaluate_agent, tasks, _progress(on_batch, ev))
        per = len(parts) // len(seeds)
        by_seed = [cells.merge_results(parts[i * per:(i + 1) * per]) for i in range(len(seeds))]
    else:
        by_seed = [evaluate_agent(registry, cfg, disc, agent, scenarios, ev, seed + VALIDATION_SEED_OFFSET,
                                  on_batch=on_batch) for seed, (_, disc, agent, _) in zip(seeds, loaded)]
    results = {}
    for seed, res in zip(seeds, by_seed):
        rates = res["success_rate"]
        mean = float(np.mean([x for levels in rates.values() for x in levels.values()]))
        results[str(seed)] = {"success_rate": rates, "mean": mean}
    return results


def _replace_failing(registry: Any, cfg: RunConfig, out: Path, val: dict[str, Any],
                     on_progress: Callable[[list[SeedProgress], float], None] | None,
                     on_batch: Callable[[str, str, int], None] | None, on_phase: Callable[..., None]) -> dict[str, Any]:
    """:func:`landing.replace_failing` with this module's training and validation; the
    new record is written to validation.json."""
    if not (cfg.train.method.forms_ensemble and cfg.train.method_options.replace_below > 0):
        return val
    factory = registry.get("agent", cfg.component("agent")[0]).factory
    rd = RunDir(out)
    trained: list[dict[str, Any]] = []

    def train_round(round_cfg: RunConfig, folder: Path) -> None:
        on_phase(f"replacement training ({folder.name}: {round_cfg.seeds} seeds)", steps=cfg.case.n_steps,
                 step_episodes=cfg.train.success_needed)
        tr = train(registry, round_cfg, folder, on_progress=on_progress,
                   resume=(folder / "progress.json").exists() or (folder / PER_SEED_DIR).exists())
        trained.append({"folder": folder.name, "wall_s": tr["wall_s"],
                        "seeds": [{"seed": x["seed"], "episodes": x["episodes"]} for x in tr["seeds"]]})
        copy_tables(factory, folder, rd, range(round_cfg.seed, round_cfg.seed + round_cfg.seeds))  # every table

    def check(seeds: list[int]) -> dict[str, Any]:
        on_phase("validation of the replacements", total=len(seeds) * len(cfg.eval_scenarios)
                 * len(cfg.eval.levels) * cfg.validation_trials)
        return validate_seeds(registry, cfg, out, seeds, on_batch)

    new = replace_failing(cfg, out, val, train_round, check)
    if "replacement" in new:
        new["replacement"]["training"] = trained
    write_json(rd.validation, new)
    return new


def run(registry: Any, cfg: RunConfig, out: Path, resume: bool = False,
        on_progress: Callable[[list[SeedProgress], float], None] | None = None,
        on_batch: Callable[[str, str, int], None] | None = None,
        on_phase: Callable[..., None] | None = None) -> dict[str, Any]:
    """Train, validate, select and evaluate: the main job. Returns the JSON summary.

    Resuming a finished run (its ``summary.json`` exists) touches nothing and returns that
    summary with ``"already_finished": True``.
    ``on_phase(name, total=trials, steps=curriculum steps)`` is called when a phase starts."""
    t0 = time.perf_counter()
    if resume and RunDir(out).summary.exists():  # nothing is written: a read-only finished run is fine
        return {**finished_summary(RunDir(out)), "already_finished": True}
    with hold_folder(out):  # one process per run folder (landing.locks)
        with cells.session(cfg.eval.workers, warm=(__name__,)):  # one pool for every evaluation phase, warmed up during training
            return _run(registry, cfg, out, t0, resume, on_progress, on_batch, on_phase)


def _first_wave(cfg: RunConfig, cells_: int, trials: int) -> int:
    """Trials of the cells that run at once: progress shows an ETA once as many are done."""
    return min(cfg.eval.workers, cells_) * trials if cfg.eval.workers > 1 else 0


def _run(registry: Any, cfg: RunConfig, out: Path, t0: float, resume: bool,
         on_progress: Callable[[list[SeedProgress], float], None] | None,
         on_batch: Callable[[str, str, int], None] | None, on_phase: Callable[..., None] | None) -> dict[str, Any]:
    phase = on_phase or (lambda *a, **k: None)
    tr = train(registry, cfg, out, resume=resume, on_progress=on_progress, on_phase=on_phase)
    levels = len(cfg.eval.levels)
    n_scen = len(cfg.eval_scenarios)
    phase("validation", total=cfg.seeds * n_scen * levels * cfg.validation_trials,
          eta_after=_first_wave(cfg, cfg.seeds * n_scen * levels, cfg.validation_trials))
    val = validate(registry, cfg, out, on_batch=on_batch)
    val = _replace_failing(registry, cfg, out, val, on_progress, on_batch, phase)
    run_seeds = [int(s) for s in val["seeds"]]
    selected, disc, agent, final_rec = final_agent(registry, cfg, out, val, load_agent)
    scenarios = cfg.eval_scenarios
    phase("evaluation", total=n_scen * levels * cfg.eval.trials, eta_after=_first_wave(cfg, n_scen * levels, cfg.eval.trials))
    ev = evaluate_agent(registry, cfg, disc, agent, scenarios, cfg.eval, cfg.seed + EVAL_SEED_OFFSET,
                        on_batch=on_batch)
    rd = RunDir(out)
    ev_out = {"seed": selected, **final_rec, "seeds": run_seeds,
              "eval_seed": cfg.seed + EVAL_SEED_OFFSET, "simulator": cfg.component("sim")[0], "case": cfg.case.name,
              **ev, **provenance()}
    write_json(rd.evaluation, ev_out)
    validated = {**val["seeds"], **val.get("left_out", {})}  # every trained seed, kept or not
    for s in tr["seeds"]:
        s["validation_success"] = validated[str(s["seed"])]["mean"]
    if "replacement" in val:
        tr["replacement"] = {**val["replacement"], "seeds": run_seeds}
    if "controller" in cfg.components:  # a baseline to compare against, same trials and protocol
        name, ctrl_cfg = cfg.component("controller")
        phase(f"evaluation of {name}", total=n_scen * levels * cfg.eval.trials,
              eta_after=_first_wave(cfg, n_scen * levels, cfg.eval.trials))
        ctrl = evaluate_controller(registry, cfg, name, ctrl_cfg, scenarios, cfg.eval, cfg.seed + EVAL_SEED_OFFSET,
                                   on_batch=on_batch)
        ev_out["controller"] = {"name": name, **ctrl}
        write_json(rd.evaluation, ev_out)
    phase("every seed", total=cfg.seeds * n_scen * levels * cfg.validation_trials)
    summary = {"train": tr, "selected_seed": selected, **final_rec,
               "eval": {"success_rate": ev["success_rate"], "clean_rate": ev.get("clean_rate", {}),
                        "metrics": ev.get("metrics", {}), "trials": ev["trials"]},
               "over_seeds": _over_seeds(registry, cfg, out, val, scenarios),
               "wall_s": time.perf_counter() - t0, "run_dir": str(out), **provenance()}
    if "controller" in ev_out:
        summary["controller"] = {"name": ev_out["controller"]["name"],
                                 "success_rate": ev_out["controller"]["success_rate"],
                                 "clean_rate": ev_out["controller"].get("clean_rate", {}),
                                 "metrics": ev_out["controller"].get("metrics", {})}
    write_json(rd.summary, summary)
    return summary


def _over_seeds(registry: Any, cfg: RunConfig, out: Path, val: dict[str, Any], scenarios: list[Scenario]) -> dict[str, Any]:
    """Every seed's success on the final evaluation's streams (``validation_trials`` landings
    per cell and seed, all seeds in one batch), with the validation, as min / mean / max."""
    seeds = [int(s) for s in val["seeds"]]
    loaded = [load_agent(registry, out, s) for s in seeds]
    agents, levels = [x[2] for x in loaded], cfg.eval.levels
    if cfg.eval.workers > 1:
        tasks = [(cfg, loaded[0][1], agents, [s], level) for s in scenarios for level in levels]
        parts = cells.map_cells(registry, cfg.eval.workers, _seeds_cell, tasks)
        rates = np.stack(parts, axis=0).reshape(len(scenarios), len(levels), len(agents)).transpose(2, 0, 1)
    else:
        rates = _seeds_cell(registry, cfg, loaded[0][1], agents, scenarios, None)
    names = [s.name for s in scenarios]
    stats = seed_statistics(val, rates, names, cfg.eval.levels)
    stats["evaluation_trials_per_seed"] = cfg.validation_trials
    return stats


def _seeds_cell(registry: Any, cfg: RunConfig, disc: Any, agents: list[Any], scenarios: list[Scenario],
                level: str | None) -> np.ndarray:
    """Success [agent, scenario, level] of every seed on the final evaluation's streams (one
    level, or all of the run's with ``level`` None); with one cell, the (agents,) column."""
    rates = evaluate_seeds(simulator_factory(registry, cfg, cfg.case), motion_factory(registry, cfg.case),
                                   cfg.case, disc, agents, scenarios, cfg.eval, cfg.body, cfg.validation_trials,
                                   cfg.seed + EVAL_SEED_OFFSET, body_resolver(registry, cfg),
                                   levels=None if level is None else [level], law=setpoint_law(cfg))
    return rates if level is None else rates[:, 0, 0]
