"""Library entry points behind the CLI: train, validate and select, evaluate, run.

``landing run`` = :func:`train` (K seeds side by side in one simulator batch) ->
:func:`validate` (each seed on validation trials disjoint from the final evaluation) ->
:func:`evaluate_agent` on the best seed (the full protocol of METHOD.md 8.1).
"""

from __future__ import annotations

import dataclasses
import platform as _platform
import signal
import subprocess
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from . import methods
from .artifacts import RUN_FORMAT_VERSION, EpisodeLog, RunDir, atomic_write_text, read_json, write_json
from .case import Scenario, TrainingCase
from .config import RunConfig, dump_toml, load_run_config, load_toml
from .env import SimulatedVehicle
from .errors import ArtifactError
from .evaluation import AgentController, EvalConfig, evaluate
from .training import EPISODE_FIELDS, SeedProgress, Trainer
from .types import PlatformGeometry, VehicleParams

__all__ = ["train", "validate", "evaluate_agent", "evaluate_controller", "run", "load_agent", "provenance",
           "simulator_factory", "motion_factory"]

VEHICLE = VehicleParams()
VALIDATION_SEED_OFFSET = 10_007  # validation trials use seed streams disjoint from the evaluation's
EVAL_SEED_OFFSET = 20_011


def provenance() -> dict[str, Any]:
    """Code version and machine, so a table can be traced to what produced it."""
    from . import __version__

    try:
        sha = subprocess.run(["git", "describe", "--always", "--dirty"], capture_output=True, text=True, timeout=5,
                             cwd=Path(__file__).resolve().parent).stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        sha = None
    import os

    return {"landing_version": __version__, "git": sha, "python": _platform.python_version(),
            "machine": f"{_platform.machine()} {os.cpu_count()} cores, {_platform.system()} {_platform.release()}"}


def simulator_factory(registry: Any, cfg: RunConfig, case: TrainingCase,
                      sim: tuple[str, Any] | None = None) -> Callable[[int], Any]:
    name, sim_cfg = sim or cfg.component("sim")
    comp = registry.get("simulator", name)
    geometry = PlatformGeometry(size_xy_m=case.platform_size_m)

    def make(n: int) -> Any:
        return comp.build(sim_cfg, n_envs=n, vehicle=VEHICLE, platform=geometry, timestep_s=cfg.vehicle.timestep_s,
                          gravity_m_s2=cfg.vehicle.gravity_m_s2, seed=cfg.seed)

    return make


def motion_factory(registry: Any, case: TrainingCase) -> Callable[[Scenario, int], Any]:
    def make(scen: Scenario, n: int) -> Any:
        comp = registry.get("platform_motion", scen.motion)
        fields = {f.name for f in dataclasses.fields(comp.config_type)}
        kw = {k: v for k, v in (("speed_m_s", scen.speed_m_s), ("radius_m", scen.radius_m)) if k in fields}
        return comp.build(comp.config_type(**kw), n_envs=n, case=case)

    return make


def _agent_meta(cfg: RunConfig, disc: Any) -> dict[str, Any]:
    return {"case": cfg.case.name, "discretizer": cfg.component("discretizer")[0],
            "state_shape": list(disc.state_shape), "hparams": {k: v for k, v in cfg.case.hparams().items()
                                                               if k in ("theta_max_deg", "f_ag_hz", "n_cs")}}


class _Interrupt:
    """SIGTERM becomes KeyboardInterrupt so a killed training writes its checkpoint first."""

    def __enter__(self) -> _Interrupt:
        try:
            self._old = signal.signal(signal.SIGTERM, self._raise)
        except ValueError:  # not the main thread
            self._old = None
        return self

    @staticmethod
    def _raise(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    def __exit__(self, *exc: Any) -> None:
        if self._old is not None:
            signal.signal(signal.SIGTERM, self._old)


def train(registry: Any, cfg: RunConfig, out: Path, resume: bool = False,
          on_progress: Callable[[list[SeedProgress], float], None] | None = None,
          checkpoint_every_s: float = 0.5) -> dict[str, Any]:
    """Train ``cfg.seeds`` agents side by side; write tables, episode log and checkpoints to ``out``."""
    rd = RunDir(out, create=True)
    case = cfg.case
    seeds = [cfg.seed + k for k in range(cfg.seeds)]
    disc_name, disc_cfg = cfg.component("discretizer")
    disc = registry.build("discretizer", disc_name, disc_cfg, case=case)
    agent_name, agent_cfg = cfg.component("agent")
    agent_comp = registry.get("agent", agent_name)
    progress: list[SeedProgress] | None = None
    if resume:
        state = read_json(rd.progress, "checkpoint")
        if state.get("format_version") != RUN_FORMAT_VERSION:
            raise ArtifactError(f"{rd.progress}: format version {state.get('format_version')!r}, expected "
                                f"{RUN_FORMAT_VERSION}; start a new run")
        if state.get("seeds") != seeds:
            raise ArtifactError(f"{rd.progress}: checkpoint has seeds {state.get('seeds')}, config asks {seeds}")
        progress = [SeedProgress.from_json(p) for p in state["progress"]]
        agents = [agent_comp.factory.load(rd.tables(s), expect={"case": case.name}) for s in seeds]
        log = EpisodeLog(rd.episodes, EPISODE_FIELDS, keep_rows=state["episodes_logged"])
        wall_before = float(state.get("wall_s", 0.0))
    else:
        atomic_write_text(rd.config, dump_toml(cfg.to_toml_dict()))
        agents = [agent_comp.build(agent_cfg, case=case, discretizer=disc, seed=s) for s in seeds]
        for a in agents:
            a.meta.update(_agent_meta(cfg, disc))
        log = EpisodeLog(rd.episodes, EPISODE_FIELDS)
        wall_before = 0.0
    n = cfg.seeds * cfg.train.envs_per_seed
    sim_name, _ = cfg.component("sim")
    plat_name, plat_cfg = cfg.component("platform")
    sim = simulator_factory(registry, cfg, case)(n)
    motion = registry.build("platform_motion", plat_name, plat_cfg, n_envs=n, case=case)
    vehicle = SimulatedVehicle(sim, motion, vehicle=VEHICLE, platform=PlatformGeometry(size_xy_m=case.platform_size_m),
                               agent_rate_hz=case.f_ag_hz, config=cfg.vehicle,
                               seed=cfg.seed * 1000 + len(progress[0].episodes_per_step if progress else []))
    t0 = time.perf_counter()
    last_ckpt = [t0]

    def checkpoint() -> None:
        log.flush()
        for s, a in zip(seeds, agents):
            a.save(rd.tables(s))
        write_json(rd.progress, {"format_version": RUN_FORMAT_VERSION, "seeds": seeds, "episodes_logged": log.rows,
                                 "wall_s": wall_before + time.perf_counter() - t0,
                                 "progress": [p.to_json() for p in trainer.progress]})
        last_ckpt[0] = time.perf_counter()

    def on_step(prog: list[SeedProgress]) -> None:
        now = time.perf_counter()
        if now - last_ckpt[0] > checkpoint_every_s:
            checkpoint()
        if on_progress is not None:
            on_progress(prog, wall_before + now - t0)

    trainer = Trainer(case, cfg.train, vehicle, agents, disc, seeds, progress=progress, on_episode=log.append,
                      on_checkpoint=checkpoint, on_progress=on_step)
    try:
        with _Interrupt():
            trainer.run()
    except KeyboardInterrupt:
        checkpoint()
        log.close()
        sim.close()
        raise
    checkpoint()
    log.close()
    sim.close()
    extra = methods.after_curriculum(registry, cfg, rd, disc, agents, seeds, _method_hooks(registry, cfg))
    wall = wall_before + time.perf_counter() - t0
    summary = {"wall_s": wall, "sim_time_s": sum(p.sim_time_s for p in trainer.progress),
               "method": cfg.train.method.value, "seeds": [
        {"seed": p.seed, "episodes": p.total_episodes, "episodes_per_step": p.episodes_per_step,
         "sim_time_per_step_s": p.sim_time_per_step_s, "wall_per_step_s": p.wall_per_step_s, "capped": p.capped,
         "unvisited_pairs": a.unvisited_pairs(), **extra.get(p.seed, {})} for p, a in zip(trainer.progress, agents)]}
    return summary


def _method_hooks(registry: Any, cfg: RunConfig) -> dict[str, Any]:
    """What a training method needs to fly more episodes: simulator, motions, vehicle."""
    case = cfg.case
    plat_name, plat_cfg = cfg.component("platform")
    make_sim = simulator_factory(registry, cfg, case)

    def make_vehicle(n: int) -> SimulatedVehicle:
        motion = registry.build("platform_motion", plat_name, plat_cfg, n_envs=n, case=case)
        return SimulatedVehicle(make_sim(n), motion, vehicle=VEHICLE, platform=PlatformGeometry(
            size_xy_m=case.platform_size_m), agent_rate_hz=case.f_ag_hz, config=cfg.vehicle, seed=cfg.seed * 1000 + 77)

    return {"make_vehicle": make_vehicle, "make_simulator": make_sim, "make_motion": motion_factory(registry, case),
            "vehicle_params": VEHICLE, "validation_seed": cfg.seed + VALIDATION_SEED_OFFSET}


def load_agent(registry: Any, run_dir: Path, seed: int | str | None = None) -> tuple[RunConfig, Any, Any, int | str]:
    """Load a run's config, discretizer and one seed's agent (default: the selected one, which
    is "ensemble" for a run of the ensemble method)."""
    rd = RunDir(run_dir)
    cfg = load_run_config(registry, load_toml(rd.config), {}, {})
    if seed is None:
        summary = read_json(rd.summary, "run summary") if rd.summary.exists() else {}
        seed = summary.get("selected_seed")
        if seed is None:
            trained = rd.trained_seeds()
            if not trained:
                raise ArtifactError(f"{rd.path} holds no trained tables (seed_*.npz); train first")
            seed = trained[0]
    disc_name, disc_cfg = cfg.component("discretizer")
    disc = registry.build("discretizer", disc_name, disc_cfg, case=cfg.case)
    agent_name, _ = cfg.component("agent")
    agent = registry.get("agent", agent_name).factory.load(
        rd.tables(seed), expect={"case": cfg.case.name, "discretizer": disc_name,
                                 "state_shape": list(disc.state_shape)})
    return cfg, disc, agent, seed


def evaluate_agent(registry: Any, cfg: RunConfig, disc: Any, agent: Any, scenarios: list[str], ev: EvalConfig,
                   seed: int, sim: tuple[str, Any] | None = None,
                   on_batch: Callable[[str, str, int], None] | None = None) -> dict[str, Any]:
    case = cfg.case
    return evaluate(lambda n: AgentController(agent, disc, case, n), simulator_factory(registry, cfg, case, sim),
                    motion_factory(registry, case), case, scenarios, ev, seed, VEHICLE, on_batch)


def evaluate_controller(registry: Any, cfg: RunConfig, name: str, controller_cfg: Any, scenarios: list[str],
                        ev: EvalConfig, seed: int, sim: tuple[str, Any] | None = None,
                        on_batch: Callable[[str, str, int], None] | None = None) -> dict[str, Any]:
    case = cfg.case
    comp = registry.get("controller", name)
    return evaluate(lambda n: comp.build(controller_cfg, case=case, n_envs=n), simulator_factory(registry, cfg, case, sim),
                    motion_factory(registry, case), case, scenarios, ev, seed, VEHICLE, on_batch)


def validate(registry: Any, cfg: RunConfig, out: Path,
             on_batch: Callable[[str, str, int], None] | None = None) -> dict[str, Any]:
    """Each seed on validation trials (every scenario, the evaluation's noise levels, trial
    draws disjoint from the final evaluation's); the best mean success is selected."""
    rd = RunDir(out)
    ev = dataclasses.replace(cfg.eval, trials=cfg.validation_trials, batch=min(cfg.eval.batch, cfg.validation_trials))
    scenarios = [s.name for s in cfg.case.scenarios]
    results = {}
    for k in range(cfg.seeds):
        seed = cfg.seed + k
        _, disc, agent, _ = load_agent(registry, out, seed)
        res = evaluate_agent(registry, cfg, disc, agent, scenarios, ev, seed + VALIDATION_SEED_OFFSET,
                             on_batch=on_batch)
        rates = res["success_rate"]
        mean = float(np.mean([x for levels in rates.values() for x in levels.values()]))
        results[str(seed)] = {"success_rate": rates, "mean": mean}
    best = max(results, key=lambda s: (results[s]["mean"], -int(s)))
    out_data = {"trials": cfg.validation_trials, "seeds": results, "selected_seed": int(best),
                "validation_seed_offset": VALIDATION_SEED_OFFSET, **provenance()}
    write_json(rd.validation, out_data)
    return out_data


def run(registry: Any, cfg: RunConfig, out: Path, resume: bool = False,
        on_progress: Callable[[list[SeedProgress], float], None] | None = None,
        on_batch: Callable[[str, str, int], None] | None = None) -> dict[str, Any]:
    """Train, validate, select and evaluate: the main job. Returns the JSON summary."""
    t0 = time.perf_counter()
    tr = train(registry, cfg, out, resume=resume, on_progress=on_progress)
    val = validate(registry, cfg, out, on_batch=on_batch)
    selected, disc, agent, final_rec = methods.final_agent(registry, cfg, out, val, load_agent)
    scenarios = [s.name for s in cfg.case.scenarios]
    ev = evaluate_agent(registry, cfg, disc, agent, scenarios, cfg.eval, cfg.seed + EVAL_SEED_OFFSET,
                        on_batch=on_batch)
    rd = RunDir(out)
    ev_out = {"seed": selected, **final_rec, "seeds": [cfg.seed + k for k in range(cfg.seeds)],
              "eval_seed": cfg.seed + EVAL_SEED_OFFSET, "simulator": cfg.component("sim")[0], "case": cfg.case.name,
              **ev, **provenance()}
    write_json(rd.evaluation, ev_out)
    for s in tr["seeds"]:
        s["validation_success"] = val["seeds"][str(s["seed"])]["mean"]
    if "controller" in cfg.components:  # a baseline to compare against, same trials and protocol
        name, ctrl_cfg = cfg.component("controller")
        ctrl = evaluate_controller(registry, cfg, name, ctrl_cfg, scenarios, cfg.eval, cfg.seed + EVAL_SEED_OFFSET,
                                   on_batch=on_batch)
        ev_out["controller"] = {"name": name, **ctrl}
        write_json(rd.evaluation, ev_out)
    summary = {"train": tr, "selected_seed": selected, **final_rec,
               "eval": {"success_rate": ev["success_rate"], "trials": ev["trials"]},
               "over_seeds": _over_seeds(registry, cfg, out, val, scenarios),
               "wall_s": time.perf_counter() - t0, "run_dir": str(out), **provenance()}
    if "controller" in ev_out:
        summary["controller"] = {"name": ev_out["controller"]["name"],
                                 "success_rate": ev_out["controller"]["success_rate"]}
    write_json(rd.summary, summary)
    return summary


def _over_seeds(registry: Any, cfg: RunConfig, out: Path, val: dict[str, Any], scenarios: list[str]) -> dict[str, Any]:
    """Every seed's success on the final evaluation's streams (``validation_trials`` landings
    per cell and seed, all seeds in one batch), with the validation, as min / mean / max."""
    seeds = [cfg.seed + k for k in range(cfg.seeds)]
    loaded = [load_agent(registry, out, s) for s in seeds]
    rates = methods.evaluate_seeds(simulator_factory(registry, cfg, cfg.case), motion_factory(registry, cfg.case),
                                   cfg.case, loaded[0][1], [x[2] for x in loaded], scenarios, cfg.eval.levels,
                                   cfg.vehicle, VEHICLE, cfg.validation_trials, cfg.seed + EVAL_SEED_OFFSET)
    stats = methods.seed_statistics(val, rates, scenarios, cfg.eval.levels)
    stats["evaluation_trials_per_seed"] = cfg.validation_trials
    return stats


def check_scenarios(case: TrainingCase, names: list[str] | None) -> list[str]:
    if not names:
        return [s.name for s in case.scenarios]
    for n in names:
        case.scenario(n)  # raises with the valid names
    return list(names)
