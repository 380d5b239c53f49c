"""``landing run`` and ``landing train``: parse, resolve the run config, call
:func:`landing.runs.run` / :func:`landing.runs.train` (the functions), print."""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Any, Callable

import click

from ..errors import ConfigError
from ..locks import hold_folder
from ..progress import from_cli as progress_from_cli
from ..progress import progress_options
from .common import WORKERS, get_registry, print_eval_table, print_json, run_config, with_workers


def _common_run_options(f: Callable[..., Any]) -> Callable[..., Any]:
    opts = [
        click.option("--sim", default=None, help="Simulator (default mujoco)."),
        click.option("--agent", default=None, help="Agent (default dq)."),
        click.option("--controller", default=None, help="Controller to compare against (e.g. pi)."),
        click.option("--platform", default=None, metavar="NAME[:KEY=VALUE,...]",
                     help="Training platform motion (default rpm) and its settings over the run file's, e.g. "
                          "ship:sea_state=3,horizontal=rpm,horizontal_config.speed_m_s=1.2."),
        click.option("--case", "case_name", default=None, help="Training case preset (default simulation-rpm1.6)."),
        click.option("--config", type=click.Path(dir_okay=False), default=None, help="TOML run file."),
        click.option("--seed", type=int, default=None, help="First seed (default 0)."),
        click.option("--seeds", type=click.IntRange(min=1), default=None, help="Agents to train (default 4)."),
        click.option("--envs", type=click.IntRange(min=1), default=None,
                     help="Environments per seed sharing its tables (default: the method's, 16 for robust and "
                          "ensemble, 1 for paper and finetune: the paper's algorithm)."),
        click.option("--curriculum", type=click.Choice(["sequential", "no-transfer", "simultaneous"]), default=None,
                     help="Curriculum mode (the paper's ablation)."),
        click.option("--method", type=click.Choice(["paper", "ensemble", "finetune", "robust"]), default=None, expose_value=False,
                     callback=lambda ctx, _p, v: ctx.meta.__setitem__("landing.method", v), help="Training method (default robust): robust: the majority vote of the validated seeds, each "
                          "trained with a finer final curriculum step, randomized latency, wind and mass and "
                          "exploration in the later steps; paper: the paper's algorithm exactly; ensemble: the "
                          "validated seeds' mean Q; finetune: paper + a 2D fine-tuning phase (landing.learning.methods)."),
        click.option("--out", type=click.Path(file_okay=False), default=None, help="Run folder (default runs/<time>)."),
        click.option("--json", "as_json", is_flag=True, help="Print a JSON summary."),
    ]
    for opt in reversed(opts):
        f = opt(f)
    return f


def _default_out(prefix: str) -> Path:
    import time

    return Path("runs") / f"{prefix}-{time.strftime('%Y%m%d-%H%M%S')}"


@click.command("run")
@_common_run_options
@click.option("--resume", "resume_dir", type=click.Path(file_okay=False), default=None,
              help="Continue a killed run in this folder (a finished run is left as it is).")
@click.option("--trials", type=click.IntRange(min=1), default=None, help="Evaluation trials per scenario (150).")
@click.option("--workers", type=WORKERS, default=None,
              help="Processes training seeds (per-seed batching, the default method's) and evaluating scenario "
                   "x noise cells side by side, 1-64 or auto (default: [eval] workers, else auto: one per core "
                   "from 30 trials per cell); results do not depend on it.")
@click.option("--dry-run", is_flag=True, help="Resolve and check the config, print it as TOML, run nothing.")
@progress_options
@click.pass_context
def run_cmd(ctx: click.Context, sim: str | None, agent: str | None, controller: str | None, platform: str | None,
            case_name: str | None, config: str | None, seed: int | None, seeds: int | None, envs: int | None,
            curriculum: str | None, out: str | None, as_json: bool, resume_dir: str | None, trials: int | None,
            workers: int | str | None, dry_run: bool, quiet: bool, progress_every: float) -> None:
    """Train K seeds, validate them and evaluate the run's agent, as --method says."""
    from .. import runs as runlib

    reg = get_registry(ctx)
    eval_over = {"trials": trials, "batch": trials} if trials else {}
    if resume_dir:
        cfg = _resume_config(ctx, resume_dir)
        out_dir = Path(resume_dir)
    else:
        cfg = run_config(ctx, sim, agent, controller, platform, case_name, config, seed, seeds, envs, curriculum,
                          eval_over, run_defaults=True)
        out_dir = Path(out) if out else _default_out("run")
    cfg = with_workers(cfg, workers, cfg.eval.trials, config, bool(resume_dir))
    if dry_run:
        _dry_run(reg, cfg, as_json)
        return
    # a second landing run on this folder is refused (landing.locks; a resume: in runlib.run)
    with hold_folder(out_dir) if not resume_dir else contextlib.nullcontext():
        if not resume_dir:
            _refuse_existing_run(out_dir)
        ctx.obj.resume_hint = f"landing run --resume {out_dir}"
        with progress_from_cli(quiet, progress_every, as_json) as prog:
            summary = runlib.run(reg, cfg, out_dir, resume=bool(resume_dir), on_progress=prog.training,
                                 on_batch=prog.evaluation, on_phase=prog.phase)
    if summary.get("already_finished"):
        click.echo(f"{out_dir} is a finished run: nothing was changed (evaluate it again with "
                   f"'landing eval {out_dir} --out FILE')", err=True)
    if as_json:
        print_json(summary)
    else:
        rows = {f"{cfg.component('agent')[0]} (seed {summary['selected_seed']})": summary["eval"]}
        if "controller" in summary:
            rows[summary["controller"]["name"]] = {**summary["controller"], "trials": summary["eval"]["trials"]}
        print_eval_table(rows, cfg.case)
        click.echo(f"train {summary['train']['wall_s']:.1f} s, total {summary['wall_s']:.1f} s; run folder {out_dir}")


def _dry_run(reg: Any, cfg: Any, as_json: bool) -> None:
    """Everything a run derives from its config, without simulating: the config is valid."""
    from ..tables import dump_toml

    hparams = cfg.case.hparams()
    disc_name, disc_cfg = cfg.component("discretizer")
    disc = reg.build("discretizer", disc_name, disc_cfg, case=cfg.case)
    agent_name, agent_cfg = cfg.component("agent")
    reg.build("agent", agent_name, agent_cfg, case=cfg.case, discretizer=disc, seed=cfg.seed)
    plat_name, plat_cfg = cfg.component("platform")
    reg.build("platform_motion", plat_name, plat_cfg, n_envs=1, case=cfg.case).state(0.0)
    from ..runs.factories import motion_factory
    from ..scenarios import apply_vehicle_tables

    make_motion = motion_factory(reg, cfg.case)
    for i, scen in enumerate(cfg.eval_scenarios):
        make_motion(scen, 1).state(0.0)
        apply_vehicle_tables(cfg.vehicle, scen.vehicle, f"eval.scenarios[{i}]")
    if "controller" in cfg.components:
        name, ctrl_cfg = cfg.component("controller")
        reg.build("controller", name, ctrl_cfg, case=cfg.case, n_envs=1)
    if as_json:
        print_json({"config": cfg.to_toml_dict(), "hparams": hparams})
    else:
        click.echo(dump_toml(cfg.to_toml_dict()), nl=False)


def _refuse_existing_run(out_dir: Path) -> None:
    from ..runs.integrity import PER_SEED_DIR

    if ((out_dir / "config.toml").exists() and not (out_dir / "progress.json").exists()
            and not (out_dir / PER_SEED_DIR).exists() and not (out_dir / "summary.json").exists()):
        raise ConfigError(f"{out_dir} holds a run killed before its first checkpoint; --resume {out_dir} "
                          f"starts its training from the beginning with its config.toml, or choose another --out")
    if (out_dir / "config.toml").exists() or (out_dir / "summary.json").exists():
        raise ConfigError(f"{out_dir} already holds a run; continue it with --resume {out_dir} "
                          f"or choose another --out")


def _resume_config(ctx: click.Context, run_dir: str) -> Any:
    from ..artifacts import RunDir
    from ..runs.config import load_run_config
    from ..tables import load_toml

    rd = RunDir(run_dir)
    return load_run_config(get_registry(ctx), load_toml(rd.config), {}, {})


@click.command("train")
@_common_run_options
@click.option("--resume", "resume_dir", type=click.Path(file_okay=False), default=None,
              help="Continue a killed training in this folder (a finished one is left as it is).")
@click.option("--workers", type=WORKERS, default=None,
              help="Processes training seeds side by side with per-seed batching ([train] batching, the robust "
                   "method's), 1-64 or auto (default: [eval] workers, else auto: one per core); results do not "
                   "depend on it.")
@click.option("--dry-run", is_flag=True, help="Resolve and check the config, print it as TOML, train nothing.")
@progress_options
@click.pass_context
def train_cmd(ctx: click.Context, sim: str | None, agent: str | None, controller: str | None, platform: str | None,
              case_name: str | None, config: str | None, seed: int | None, seeds: int | None, envs: int | None,
              curriculum: str | None, out: str | None, as_json: bool, resume_dir: str | None,
              workers: int | str | None, dry_run: bool, quiet: bool, progress_every: float) -> None:
    """Train K seeds as --method says, without validation or evaluation."""
    from .. import runs as runlib
    from ..runs.cells import AUTO_MIN_TRIALS

    if resume_dir:
        cfg = _resume_config(ctx, resume_dir)
        out_dir = Path(resume_dir)
    else:
        cfg = run_config(ctx, sim, agent, controller, platform, case_name, config, seed, seeds, envs, curriculum,
                         run_defaults=True)  # the same default method as landing run
        out_dir = Path(out) if out else _default_out("train")
    # auto: a core per worker (training tasks are long, whatever the evaluation's trial count)
    cfg = with_workers(cfg, workers, AUTO_MIN_TRIALS, config, bool(resume_dir))
    if dry_run:
        _dry_run(get_registry(ctx), cfg, as_json)
        return
    with hold_folder(out_dir):
        if not resume_dir:
            _refuse_existing_run(out_dir)
        ctx.obj.resume_hint = f"landing train --resume {out_dir}"
        with progress_from_cli(quiet, progress_every, as_json) as prog:
            summary = runlib.train(get_registry(ctx), cfg, out_dir, resume=bool(resume_dir),
                                   on_progress=prog.training, on_phase=prog.phase)
    summary["run_dir"] = str(out_dir)
    if as_json:
        print_json(summary)
    else:
        for s in summary["seeds"]:
            click.echo(f"seed {s['seed']}: {s['episodes']} episodes {s['episodes_per_step']}, "
                       f"{s['unvisited_pairs']} unvisited pairs")
        click.echo(f"train {summary['wall_s']:.1f} s; run folder {out_dir}")
