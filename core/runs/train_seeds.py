"""Training a run's seeds: the curriculum of :mod:`landing.learning.training` with checkpoints,
resume and the episode log.

``batching = "joint"`` trains the K seeds side by side in one simulator batch (the paper method's
default); ``"per-seed"`` (the robust method's) trains each seed in a simulator and a folder of its
own (``per_seed/<s>/``), the seeds side by side in the worker pool (:mod:`.cells`), then merges
the folders into the run folder, so a seed's tables depend on its seed and the config only.
SIGTERM and Ctrl-C checkpoint before the process exits; ``--resume`` continues from there."""

from __future__ import annotations

import dataclasses
import json
import signal
from collections import deque
import time
import warnings
from pathlib import Path
from typing import Any, Callable

from .. import snapshot
from ..artifacts import RUN_FORMAT_VERSION, EpisodeLog, RunDir, atomic_write_text, read_json, write_json
from ..errors import ArtifactError, ConfigError, LandingWarning
from ..learning.training import SeedBatching, SeedProgress, Trainer
from ..locks import hold_folder
from ..tables import dump_toml
from ..types import PlatformGeometry
from ..vehicle.simulated import SimulatedVehicle
from . import cells
from .config import RunConfig
from .factories import (
    VALIDATION_SEED_OFFSET,
    body_resolver,
    episode_fields,
    motion_factory,
    simulator_factory,
)
from .integrity import PER_SEED_DIR, check_trained_for, trained_for
from .selection import after_curriculum

__all__ = ["train"]


def _agent_meta(cfg: RunConfig, disc: Any) -> dict[str, Any]:
    return {"case": cfg.case.name, "discretizer": cfg.component("discretizer")[0],
            "state_shape": list(disc.state_shape), "hparams": {k: v for k, v in cfg.case.hparams().items()
                                                               if k in ("theta_max_deg", "f_ag_hz", "n_cs")},
            "trained_for": trained_for(cfg.case)}  # compared when the tables are loaded (.integrity)


class _Interrupt:
    """SIGTERM becomes KeyboardInterrupt so a killed training writes its checkpoint first.

    With ``flag`` (a list), SIGTERM and SIGINT only append to it: the training loop stops at
    the top of its next agent step (a state the checkpoint captures whole) and the caller
    checkpoints there and raises KeyboardInterrupt."""

    def __init__(self, flag: list[int] | None = None) -> None:
        self.flag = flag
        self._old: dict[int, Any] = {}

    def __enter__(self) -> _Interrupt:
        sigs = (signal.SIGTERM,) if self.flag is None else (signal.SIGTERM, signal.SIGINT)
        for sig in sigs:
            try:
                self._old[sig] = signal.signal(sig, self._raise if self.flag is None else self._note)
            except ValueError:  # not the main thread
                pass
        return self

    @staticmethod
    def _raise(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    def _note(self, signum: int, frame: Any) -> None:
        assert self.flag is not None
        self.flag.append(signum)

    def __exit__(self, *exc: Any) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)


def train(registry: Any, cfg: RunConfig, out: Path, resume: bool = False,
          on_progress: Callable[[list[SeedProgress], float], None] | None = None,
          checkpoint_every_s: float = 2.0, on_phase: Callable[..., None] | None = None,
          after: bool = True) -> dict[str, Any]:
    """:func:`_train` holding the folder's lock (:mod:`landing.locks`): a second process
    training into ``out`` is refused with the holder's PID."""
    with hold_folder(out):
        return _train(registry, cfg, Path(out), resume, on_progress, checkpoint_every_s, on_phase, after)


def _train(registry: Any, cfg: RunConfig, out: Path, resume: bool = False,
           on_progress: Callable[[list[SeedProgress], float], None] | None = None,
           checkpoint_every_s: float = 2.0, on_phase: Callable[..., None] | None = None,
           after: bool = True) -> dict[str, Any]:
    """Train ``cfg.seeds`` agents side by side; write tables, episode log and checkpoints to ``out``.

    ``[train] batching = "per-seed"`` trains each seed in a simulator (and a folder) of its own,
    in ``[eval] workers`` processes, then merges the folders into ``out`` (:func:`_train_per_seed`).
    Resuming a training whose seeds have all finished writes nothing and returns its summary.
    ``after``: run the method's post-curriculum phase (fine-tuning) as well."""
    rd = RunDir(out, create=True)
    trains_itself = getattr(registry.get("agent", cfg.component("agent")[0]).factory, "trains_itself", False)
    checkpoints = [rd.progress, out / PER_SEED_DIR, *(out.glob(f"{SELF_CHECKPOINT}*") if trains_itself else [])]
    if resume and not any(p.exists() for p in checkpoints):
        warnings.warn(f"{out} has no checkpoint (killed before its first one): its training starts from the "
                      f"beginning with its config.toml", LandingWarning, stacklevel=2)
        resume = False
    if trains_itself:
        if on_phase is not None:
            on_phase("training", steps=1)  # one phase: no curriculum
        return _train_self(registry, cfg, out, resume, on_progress)
    if on_phase is not None:
        on_phase("training", steps=1 if cfg.train.curriculum.value == "simultaneous" else cfg.case.n_steps,
                 step_episodes=cfg.train.success_needed)
    # (a per-seed training's merged checkpoint is a finished joint one: resumed below)
    if cfg.train.batching is SeedBatching.PER_SEED and cfg.seeds > 1 and not (resume and rd.progress.exists()):
        return _train_per_seed(registry, cfg, out, resume, on_progress, checkpoint_every_s)
    case = cfg.case
    seeds = [cfg.seed + k for k in range(cfg.seeds)]
    disc_name, disc_cfg = cfg.component("discretizer")
    disc = registry.build("discretizer", disc_name, disc_cfg, case=case)
    agent_name, agent_cfg = cfg.component("agent")
    agent_comp = registry.get("agent", agent_name)
    progress: list[SeedProgress] | None = None
    sim_name, _ = cfg.component("sim")
    exact = _exact_resume(registry.get("simulator", sim_name).features, cfg)
    if resume:
        state = read_json(rd.progress, "checkpoint")
        if not isinstance(state, dict):
            raise ArtifactError(f"{rd.progress}: the checkpoint is damaged (not a JSON object); start a new run")
        if state.get("format_version") != RUN_FORMAT_VERSION:
            raise ArtifactError(f"{rd.progress}: format version {state.get('format_version')!r}, expected "
                                f"{RUN_FORMAT_VERSION}; start a new run")
        if state.get("seeds") != seeds:
            raise ArtifactError(f"{rd.progress}: checkpoint has seeds {state.get('seeds')}, config asks {seeds}")
        progress = _checkpoint_progress(rd, state)
        if not exact and cfg.vehicle.fc == "rotors" and not all(p.finished for p in progress):
            # no engine state to checkpoint (PyBullet, JSBSim), but the training is deterministic:
            # training again from the beginning gives the uninterrupted run's result
            warnings.warn(f"{out}: {sim_name} has no engine-state checkpoint, so --resume trains again from the "
                          f"beginning (the result equals an uninterrupted training; the time already spent is "
                          f"spent again)", LandingWarning, stacklevel=2)
            progress, resume = None, False
    if resume:
        assert progress is not None
        agents = [agent_comp.factory.load(rd.tables(s), expect={"case": case.name,
                                                                "shape": [*disc.state_shape, case.n_actions]})
                  for s in seeds]
        for s, a in zip(seeds, agents):
            check_trained_for(a, case, rd.tables(s).with_suffix(".json"), rd.config)
        if all(p.finished for p in progress):  # finished work is never rewritten
            extra = (after_curriculum(registry, cfg, rd, disc, agents, seeds, _method_hooks(registry, cfg))
                     if after else {})
            return _train_summary(float(state.get("wall_s", 0.0)), progress, agents, cfg, extra)
        log = EpisodeLog(rd.episodes, episode_fields(cfg), keep_rows=_logged_rows(rd, state))
        wall_before = float(state.get("wall_s", 0.0))
    else:
        atomic_write_text(rd.config, dump_toml(cfg.to_toml_dict()))
        agents = [agent_comp.build(agent_cfg, case=case, discretizer=disc, seed=s) for s in seeds]
        for a in agents:
            a.meta.update(_agent_meta(cfg, disc))
        log = EpisodeLog(rd.episodes, episode_fields(cfg))
        wall_before = 0.0
    n = cfg.seeds * cfg.train.envs_per_seed
    plat_name, plat_cfg = cfg.component("platform")
    sim = simulator_factory(registry, cfg, case)(n)
    if exact and not (hasattr(sim, "get_state") and hasattr(sim, "set_state")):
        raise ConfigError(f"simulator {sim_name} announces the feature 'state' but has no get_state/set_state; "
                          f"fix the plugin (docs/PLUGINS.md, simulator features)")
    motion = registry.build("platform_motion", plat_name, plat_cfg, n_envs=n, case=case)
    vehicle = SimulatedVehicle(sim, motion, vehicle=cfg.body, platform=PlatformGeometry(size_xy_m=case.platform_size_m),
                               agent_rate_hz=case.f_ag_hz, config=cfg.vehicle,
                               seed=cfg.seed * 1000 + len(progress[0].episodes_per_step if progress else []),
                               true_vehicle=cfg.true_body)
    t0 = time.perf_counter()
    last_ckpt = [t0]
    due = [False]  # a curriculum step ended: checkpoint at the end of this agent step
    n_snap = [int(state.get("snapshot", {}).get("id", 0)) if resume and isinstance(state.get("snapshot"), dict) else 0]

    def checkpoint(whole: bool = True) -> None:
        """Tables, log and progress; with ``whole`` (between two agent steps) also the whole
        training state (:mod:`landing.snapshot`), from which --resume goes on to the last digit."""
        log.flush()
        if exact and not whole:  # mid-step: the last whole checkpoint stays the one --resume goes on from
            return
        for s, a in zip(seeds, agents):
            a.save(rd.tables(s))
        record: dict[str, Any] = {"format_version": RUN_FORMAT_VERSION, "seeds": seeds, "episodes_logged": log.rows,
                                  "wall_s": wall_before + time.perf_counter() - t0,
                                  "progress": [p.to_json() for p in trainer.progress]}
        old = sorted(rd.path.glob("snapshot-*.npz"))
        if exact and whole and not all(p.finished for p in trainer.progress):
            n_snap[0] += 1
            name = f"snapshot-{n_snap[0]}.npz"
            record["snapshot"] = {"id": n_snap[0], "file": name, "state": snapshot.write(rd.path / name, trainer)}
        write_json(rd.progress, record)
        for p in old:  # the checkpoint in progress.json no longer needs them
            if p.name != record.get("snapshot", {}).get("file"):
                p.unlink(missing_ok=True)
        last_ckpt[0] = time.perf_counter()
        due[0] = False

    def on_step(prog: list[SeedProgress]) -> None:
        now = time.perf_counter()
        if due[0] or now - last_ckpt[0] > checkpoint_every_s:
            checkpoint()
        if on_progress is not None:
            on_progress(prog, wall_before + now - t0)

    trainer = Trainer(case, cfg.train, vehicle, agents, disc, seeds, progress=progress, on_episode=log.append,
                      on_checkpoint=lambda: due.__setitem__(0, True), on_progress=on_step)
    restored = False
    if resume and isinstance(state.get("snapshot"), dict) and exact:
        snap = state["snapshot"]
        try:
            snapshot.read(rd.path / str(snap.get("file")), trainer, snap.get("state"))
            restored = True
        except ArtifactError as exc:  # checked before anything was restored: resume as before
            warnings.warn(f"{exc}; the resumed training continues from its tables and progress, not equal "
                          f"to an uninterrupted one", LandingWarning, stacklevel=2)
    elif resume and not exact:  # a firmware flight controller: a process whose state and timing are its own
        warnings.warn(f"{out}: {cfg.component('sim')[0]} with flight controller {cfg.vehicle.fc} has no exact "
                      f"checkpoint; the resumed training continues from its tables and progress, not "
                      f"equal to an uninterrupted one", LandingWarning, stacklevel=2)
    elif resume:
        warnings.warn(f"{rd.progress} has no whole-state snapshot (an older checkpoint): the resumed training "
                      f"continues from its tables and progress, not equal to an uninterrupted one",
                      LandingWarning, stacklevel=2)
    stopped: list[int] = []
    # the checkpoints after a stop are written with the signals still only noted: a second
    # SIGTERM (a worker's parent died: the kernel's and the lifeline's) must not cut them short
    with _Interrupt(stopped):
        try:
            trainer.run(stop=lambda: bool(stopped), restored=restored)
        except KeyboardInterrupt:  # (not from the signals: they stop the loop) checkpoint what is consistent
            checkpoint(whole=False)
            log.close()
            sim.close()
            raise
        if stopped:  # SIGTERM / Ctrl-C: the loop stopped between two agent steps
            checkpoint()
            log.close()
            sim.close()
            raise KeyboardInterrupt
    checkpoint()
    log.close()
    sim.close()
    extra = after_curriculum(registry, cfg, rd, disc, agents, seeds, _method_hooks(registry, cfg)) if after else {}
    return _train_summary(wall_before + time.perf_counter() - t0, trainer.progress, agents, cfg, extra)


# PER_SEED_DIR (.integrity): a per-seed training's folders, one per seed, until they are merged


def _train_seed(registry: Any, cfg: RunConfig, folder: str, checkpoint_every_s: float,
                on_progress: Callable[[list[SeedProgress], float], None] | None = None) -> dict[str, Any]:
    """One seed's training in its folder, resumed if it has a checkpoint (a worker's task)."""
    path = Path(folder)
    return train(registry, cfg, path, resume=(path / "progress.json").exists(), on_progress=on_progress,
                 checkpoint_every_s=checkpoint_every_s, after=False)


def _seed_checkpoint(folder: Path, seed: int) -> SeedProgress:
    """A seed folder's newest checkpointed progress (a fresh one before its first checkpoint;
    a checkpoint being replaced is read on the next poll)."""
    try:
        return SeedProgress.from_json(json.loads((folder / "progress.json").read_text())["progress"][0])
    except (OSError, ValueError, KeyError, IndexError, TypeError):
        return SeedProgress(seed=seed)


def copy_tables(factory: Any, src: Path, dst: RunDir, seeds: Any) -> None:
    """The seeds' tables (and metadata) from the training folder ``src`` into ``dst``."""
    for s in seeds:
        factory.load(RunDir(src).tables(s)).save(dst.tables(s))


def _train_per_seed(registry: Any, cfg: RunConfig, out: Path, resume: bool,
                    on_progress: Callable[[list[SeedProgress], float], None] | None,
                    checkpoint_every_s: float) -> dict[str, Any]:
    """``batching = "per-seed"``: seed s trains alone in ``out/per_seed/<s>/`` (a training folder
    of its own, resumable), the seeds side by side in ``cfg.eval.workers`` processes (the open
    :func:`landing.runs.cells.session`'s); then their tables, episode logs (in seed order) and
    progress are merged into ``out``, which then looks like any run's, and the seed folders are
    removed. Results do not depend on the number of workers (tests/test_training.py)."""
    import shutil

    rd = RunDir(out, create=True)
    seeds = [cfg.seed + k for k in range(cfg.seeds)]
    factory = registry.get("agent", cfg.component("agent")[0]).factory
    disc_name, disc_cfg = cfg.component("discretizer")
    disc = registry.build("discretizer", disc_name, disc_cfg, case=cfg.case)
    base = out / PER_SEED_DIR
    if not resume:
        atomic_write_text(rd.config, dump_toml(cfg.to_toml_dict()))
        shutil.rmtree(base, ignore_errors=True)  # a new training, not the rest of an old one
    folders = {s: base / str(s) for s in seeds}
    wall_before = max((float(json.loads((f / "progress.json").read_text()).get("wall_s", 0.0))
                       for f in folders.values() if (f / "progress.json").exists()), default=0.0) if resume else 0.0
    t0 = time.perf_counter()
    done: dict[int, SeedProgress] = {}

    def report(live: dict[int, SeedProgress]) -> None:
        if on_progress is not None:
            on_progress([done.get(s) or live.get(s) or _seed_checkpoint(folders[s], s) for s in seeds],
                        wall_before + time.perf_counter() - t0)

    tasks = [(dataclasses.replace(cfg, seed=s, seeds=1), str(folders[s]), checkpoint_every_s) for s in seeds]
    if cfg.eval.workers <= 1:
        for s, task in zip(seeds, tasks):
            _train_seed(registry, *task, on_progress=lambda prog, _w, s=s: report({s: prog[0]}))
            done[s] = _seed_checkpoint(folders[s], s)
    else:
        with _Interrupt():  # SIGTERM: the workers checkpoint (landing.runs.cells passes it on)
            cells.map_cells(registry, cfg.eval.workers, _train_seed, tasks, on_wait=lambda: report({}))
    wall = wall_before + time.perf_counter() - t0
    # merge: tables, the episode logs in seed order, the progress; then the seed folders go
    progress = [_seed_checkpoint(folders[s], s) for s in seeds]
    for s in seeds:
        copy_tables(factory, folders[s], rd, [s])
    rows, parts = 0, []
    for i, s in enumerate(seeds):
        lines = (folders[s] / "episodes.csv").read_text(encoding="utf-8").splitlines(keepends=True)
        parts.extend(lines if i == 0 else lines[1:])
        rows += len(lines) - 1
    atomic_write_text(rd.episodes, "".join(parts))
    write_json(rd.progress, {"format_version": RUN_FORMAT_VERSION, "seeds": seeds, "episodes_logged": rows,
                             "wall_s": wall, "batching": SeedBatching.PER_SEED.value,
                             "progress": [p.to_json() for p in progress]})
    shutil.rmtree(base, ignore_errors=True)
    agents = [factory.load(rd.tables(s), expect={"case": cfg.case.name}) for s in seeds]
    extra = after_curriculum(registry, cfg, rd, disc, agents, seeds, _method_hooks(registry, cfg))
    return _train_summary(wall, progress, agents, cfg, extra)


SELF_CHECKPOINT = "training_"  # + seed + ".pt": a self-training agent's mid-training checkpoint


def _train_self(registry: Any, cfg: RunConfig, out: Path, resume: bool,
                on_progress: Callable[[list[SeedProgress], float], None] | None) -> dict[str, Any]:
    """An agent that runs its own training loop (``factory.trains_itself``: deep RL agents,
    docs/DEEP_RL.md) on the 2D landing task of the run's config: the run's case, simulator,
    platform motion, bodies and vehicle tables. Per seed: ``agent.learn(make_env, seed,
    curve_path, on_progress)`` where ``make_env(n)`` is a natively batched
    :class:`landing.learning.gym_envs.LandingVectorEnv` core of n environments; then the agent
    is saved as ``seed_<s>.npz`` / ``.json``, and ``progress.json`` records the seed finished.
    The seeds train one after another; the agent writes its mid-training checkpoint to
    ``training_<seed>.pt`` (removed once the seed's policy is saved), from which a resumed run goes
    on; a resumed run keeps the seeds that finished."""
    from ..learning.gym_envs import _Landing2D

    rd = RunDir(out, create=True)
    case = cfg.case
    seeds = [cfg.seed + k for k in range(cfg.seeds)]
    disc_name, disc_cfg = cfg.component("discretizer")
    disc = registry.build("discretizer", disc_name, disc_cfg, case=case)
    agent_name, agent_cfg = cfg.component("agent")
    comp = registry.get("agent", agent_name)
    plat_name, plat_cfg = cfg.component("platform")
    make_sim = simulator_factory(registry, cfg, case)
    state = read_json(rd.progress, "checkpoint") if resume and rd.progress.exists() else None
    done = {int(p["seed"]): p for p in (state or {}).get("progress", []) if p.get("finished")}
    if not resume:
        atomic_write_text(rd.config, dump_toml(cfg.to_toml_dict()))
        for stale in rd.path.glob(f"{SELF_CHECKPOINT}*"):  # a fresh training never goes on from an old one
            stale.unlink()
    records: list[dict[str, Any]] = list((state or {}).get("seeds_record", []))
    t_all = time.perf_counter()

    def make_env(n: int, seed: int, reward: str = "paper") -> Any:
        motion = registry.build("platform_motion", plat_name, plat_cfg, n_envs=n, case=case)
        veh = SimulatedVehicle(make_sim(n), motion, vehicle=cfg.body, platform=PlatformGeometry(
            size_xy_m=case.platform_size_m), agent_rate_hz=case.f_ag_hz, config=cfg.vehicle, seed=seed * 1000,
            true_vehicle=cfg.true_body)
        return _Landing2D(n, case, "", "", seed, reward=reward, vehicle=veh)

    progress = []
    for s in seeds:
        if s in done:
            progress.append(SeedProgress.from_json(done[s]))
            continue
        agent = comp.build(agent_cfg, case=case, discretizer=disc, seed=s)
        agent.meta.update(_agent_meta(cfg, disc))
        t0 = time.perf_counter()

        def tick(env_steps: int, episodes: int, last: list[int], s: int = s) -> None:
            """The line shows the seed's episodes and its successes among the last 100."""
            if on_progress is not None:
                live = SeedProgress(seed=s, total_episodes=episodes, episodes_done=episodes,
                                    successes=deque(last[-100:]))
                on_progress([*progress, live], time.perf_counter() - t_all)

        ckpt = rd.path / f"{SELF_CHECKPOINT}{s}.pt"
        rec = agent.learn(make_env, seed=s, curve_path=rd.path / f"curve_{s}.csv", on_progress=tick,
                          checkpoint_path=ckpt, resume=resume)
        agent.save(rd.tables(s))
        ckpt.unlink(missing_ok=True)
        wall = float(rec.get("learn_wall_s", time.perf_counter() - t0))  # a resumed seed's includes the time before
        records = [r for r in records if r.get("seed") != s] + [{"seed": s, "wall_s": wall, **rec}]
        p = SeedProgress(seed=s, total_episodes=int(rec.get("episodes", 0)), finished=True,
                         sim_time_s=float(rec.get("env_steps", 0)) / case.f_ag_hz, wall_per_step_s=[wall])
        progress.append(p)
        done[s] = p.to_json()
        write_json(rd.progress, {"format_version": RUN_FORMAT_VERSION, "seeds": seeds, "episodes_logged": 0,
                                 "wall_s": sum(r["wall_s"] for r in records), "seeds_record": records,
                                 "progress": [done[x] for x in seeds if x in done]})
    if not rd.episodes.exists():  # the tabular episode log's columns; deep agents log curve_<seed>.csv
        EpisodeLog(rd.episodes, episode_fields(cfg)).close()
    by_seed = {r["seed"]: r for r in records}
    return {"wall_s": sum(r["wall_s"] for r in records), "sim_time_s": sum(p.sim_time_s for p in progress),
            "method": cfg.train.method.value, "agent": agent_name,
            "seeds": [{"seed": p.seed, "episodes": p.total_episodes, "capped": False, **by_seed.get(p.seed, {})}
                      for p in progress]}


def _exact_resume(sim_features: frozenset[str], cfg: RunConfig) -> bool:
    """Whether the whole training state can be checkpointed: the simulator announces the
    feature ``state`` (``get_state``/``set_state`` of its engine: MuJoCo) and the flight
    controller is the core's own RotorS emulation (numpy state; a firmware in the loop is a
    process of its own)."""
    return "state" in sim_features and cfg.vehicle.fc == "rotors"


def _train_summary(wall: float, progress: list[SeedProgress], agents: list[Any], cfg: RunConfig,
                   extra: dict[int, dict[str, Any]] | None = None) -> dict[str, Any]:
    extra = extra or {}
    return {"wall_s": wall, "sim_time_s": sum(p.sim_time_s for p in progress), "method": cfg.train.method.value,
            "seeds": [{"seed": p.seed, "episodes": p.total_episodes, "episodes_per_step": p.episodes_per_step,
                       "sim_time_per_step_s": p.sim_time_per_step_s, "wall_per_step_s": p.wall_per_step_s,
                       "capped": p.capped, "unvisited_pairs": a.unvisited_pairs(), **extra.get(p.seed, {})}
                      for p, a in zip(progress, agents)]}


def _method_hooks(registry: Any, cfg: RunConfig) -> dict[str, Any]:
    """What a training method needs to fly more episodes: simulator, motions, vehicle."""
    case = cfg.case
    plat_name, plat_cfg = cfg.component("platform")
    make_sim = simulator_factory(registry, cfg, case)

    def make_vehicle(n: int) -> SimulatedVehicle:
        motion = registry.build("platform_motion", plat_name, plat_cfg, n_envs=n, case=case)
        return SimulatedVehicle(make_sim(n), motion, vehicle=cfg.body, platform=PlatformGeometry(
            size_xy_m=case.platform_size_m), agent_rate_hz=case.f_ag_hz, config=cfg.vehicle, seed=cfg.seed * 1000 + 77,
            true_vehicle=cfg.true_body)

    return {"make_vehicle": make_vehicle, "make_simulator": make_sim, "make_motion": motion_factory(registry, case),
            "vehicle_params": cfg.body, "bodies": body_resolver(registry, cfg),
            "validation_seed": cfg.seed + VALIDATION_SEED_OFFSET, "scenarios": cfg.eval_scenarios}


def finished_summary(rd: RunDir) -> dict[str, Any]:
    """A finished run's summary.json, checked to have what a summary has (it is printed as is)."""
    s = read_json(rd.summary, "run summary")

    def number(x: Any) -> bool:
        return isinstance(x, (int, float)) and not isinstance(x, bool)

    ev, tr = s.get("eval"), s.get("train")
    rates = ev.get("success_rate") if isinstance(ev, dict) else None
    ok = ((isinstance(s.get("selected_seed"), int) or s.get("selected_seed") == "ensemble") and number(s.get("wall_s")) and isinstance(tr, dict)
          and number(tr.get("wall_s")) and isinstance(rates, dict) and rates and isinstance(ev.get("trials"), int)
          and all(isinstance(v, dict) and v and all(number(x) for x in v.values()) for v in rates.values()))
    ctrl = s.get("controller")
    if ctrl is not None and not (isinstance(ctrl, dict) and isinstance(ctrl.get("name"), str)
                                 and isinstance(ctrl.get("success_rate"), dict)):
        ok = False
    if not ok:
        raise ArtifactError(f"{rd.summary} is damaged (selected_seed, wall_s, train.wall_s, eval.success_rate or "
                            f"eval.trials missing or of the wrong type); delete it to evaluate the run again")
    return s


def _logged_rows(rd: RunDir, state: dict[str, Any]) -> int:
    rows = state.get("episodes_logged")
    if isinstance(rows, bool) or not isinstance(rows, int) or rows < 0:
        raise ArtifactError(f"{rd.progress}: episodes_logged = {rows!r} must be an integer >= 0; "
                            f"the checkpoint is damaged, start a new run")
    return rows


def _checkpoint_progress(rd: RunDir, state: Any) -> list[SeedProgress]:
    try:
        return [SeedProgress.from_json(p) for p in state["progress"]]
    except (KeyError, TypeError, ValueError) as exc:
        raise ArtifactError(f"{rd.progress}: the checkpoint is damaged ({type(exc).__name__}: {exc}); "
                            f"start a new run") from None
