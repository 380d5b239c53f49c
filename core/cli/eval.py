"""``landing eval``: evaluate saved agents and controllers side by side on any simulator and
conditions (scenarios, suites, wind, flight controller), print the table."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from ..errors import ConfigError
from ..evaluation.suites import suite_reference
from ..noise import NOISE_HELP
from ..progress import from_cli as progress_from_cli
from ..progress import progress_options
from .common import WORKERS, get_registry, print_eval_table, print_json, resolve_workers, run_config


@click.command("eval")
@click.argument("run_dirs", nargs=-1, type=click.Path(file_okay=False))
@click.option("--seed", "agent_seed", type=int, default=None, help="Which trained seed (default: the selected one).")
@click.option("--controller", "controllers", multiple=True, help="Controller(s) to evaluate, e.g. pi.")
@click.option("--sim", default=None, help="Simulator (default: the run's, else mujoco).")
@click.option("--case", "case_name", default=None, help="Case for controllers (default simulation-rpm1.6).")
@click.option("--scenarios", default=None,
              help="Comma-separated scenarios: case scenarios (static, rpm1.6, eight, rpmSPEED), names from "
                   "[[eval.scenarios]], or platform motions MOTION[:KEY=VALUE...] (default: the run's).")
@click.option("--config", "conditions", type=click.Path(dir_okay=False), default=None,
              help="TOML file of conditions: [vehicle...] (body, true_body, observer, disturbance) and "
                   "[eval...] tables, [[eval.scenarios]].")
@click.option("--suite", default=None,
              help="A scenario suite: a shipped one (robust) or a TOML file of [[eval.scenarios]].")
@click.option("--trials", type=click.IntRange(min=1), default=150, show_default=True,
              help="Landings per scenario and noise level (the paper: 150).")
@click.option("--noise", default=None, metavar="none|paper|both|NAME", help=NOISE_HELP)
@click.option("--workers", type=WORKERS, default=None,
              help="Processes evaluating scenario x noise cells side by side, 1-64 or auto (default: [eval] "
                   "workers, else auto: one per core from 30 trials per cell); results do not depend on it.")
@click.option("--eval-seed", type=click.IntRange(0, 10 ** 9), default=None, help="Seed of the trial draws (default: the final evaluation's).")
@click.option("--wind", "wind_m_s", type=click.FloatRange(min=0), default=None,
              help="Mean wind speed (m/s), on every simulator ([vehicle.disturbance.wind] speed_m_s).")
@click.option("--wind-direction", "wind_dir_deg", type=float, default=None,
              help="Direction the wind blows toward, degrees from +x (east) counter-clockwise (default 0).")
@click.option("--gusts", is_flag=True, help="Dryden turbulence on top of the mean wind (MIL-HDBK-1797 low altitude).")
@click.option("--fc", default=None, help="Flight controller (default: the run's, rotors), e.g. betaflight "
                                         "([vehicle] fc; its files go to RUN_DIR/fc).")
@click.option("--out", type=click.Path(dir_okay=False), default=None, help="Also write the results JSON here.")
@click.option("--force", is_flag=True, help="Replace an existing --out file.")
@click.option("--json", "as_json", is_flag=True, help="Print the results as JSON (no table, no progress).")
@progress_options
@click.pass_context
def eval_cmd(ctx: click.Context, run_dirs: tuple[str, ...], agent_seed: int | None, controllers: tuple[str, ...],
             sim: str | None, case_name: str | None, scenarios: str | None, conditions: str | None, suite: str | None,
             trials: int,
             noise: str | None, eval_seed: int | None, wind_m_s: float | None, wind_dir_deg: float | None, gusts: bool,
             fc: str | None, out: str | None, force: bool, as_json: bool, quiet: bool, progress_every: float,
             workers: int | str | None) -> None:
    """Evaluate saved agents and/or controllers with the paper's protocol, side by side."""
    from .. import runs as runlib
    from ..artifacts import output_file, write_results

    if not run_dirs and not controllers:
        raise ConfigError("nothing to evaluate: give a run folder and/or --controller NAME")
    if out:  # checked and locked before the work starts (landing.artifacts.output_file)
        ctx.with_resource(output_file(out, force))
    reg = get_registry(ctx)
    from ..runs.config import overlay_conditions

    results: dict[str, Any] = {}
    case = None
    cond = _conditions(conditions, wind_m_s, wind_dir_deg, gusts, suite)
    reference = suite_reference(suite)
    if reference is not None and noise is None:
        noise = reference["noise"]  # the suite's sensing chain is its noise
    if fc is not None:
        reg.get("flight_controller", fc)  # an unknown name lists the installed ones
        cond = cond or {}
        cond.setdefault("vehicle", {})["fc"] = fc
    with progress_from_cli(quiet, progress_every, as_json) as prog:
        agent_cfg = None  # the first run's: a controller beside it flies its trials and vertical law
        used: dict[str, int] = {}
        for rd in run_dirs:
            cfg, disc, agent, s = runlib.load_agent(reg, Path(rd), agent_seed)
            agent_cfg = agent_cfg or cfg
            if case_name and case_name != cfg.case.name:
                raise ConfigError(f"{rd} was trained for case {cfg.case.name}, not {case_name}; drop --case")
            if cond is not None:
                run_cond = cond if fc is None else {**cond, "vehicle": {**cond["vehicle"], "fc_dir": str(Path(rd) / "fc")}}
                cfg = overlay_conditions(reg, cfg, run_cond, conditions or "--wind/--fc")
            case = cfg.case
            _check_reference_case(reference, suite, case.name, f"{rd} was trained for case {case.name}")
            names = runlib.check_scenarios(reg, cfg, scenarios)
            ev = _eval_config(cfg, trials, noise, workers)
            sim_pair = _sim_pair(reg, sim) if sim else None
            prog.phase(f"evaluation of {Path(rd).name} (seed {s})", total=len(names) * len(ev.levels) * ev.trials,
                       eta_after=_first_wave(ev, len(names) * len(ev.levels)))
            key = f"{Path(rd).name} (seed {s})"
            used[key] = eval_seed if eval_seed is not None else cfg.seed + runlib.EVAL_SEED_OFFSET
            res = runlib.evaluate_agent(reg, cfg, disc, agent, names, ev, used[key], sim=sim_pair,
                                        on_batch=prog.evaluation)
            results[key] = {**res, "seed": s, "simulator": sim or cfg.component("sim")[0],
                                                      "flight_controller": cfg.vehicle.fc}
        for name in controllers:
            if agent_cfg is not None:  # beside a run: its case (with its overrides) and its vehicle, the same trials
                from ..runs.config import load_run_config

                data = agent_cfg.to_toml_dict()
                data["controller"] = {name: (data.get("controller") or {}).get(name, {})}
                if sim:
                    data.pop("sim", None)
                cfg = load_run_config(reg, data, {"sim": sim}, {})
            else:
                cfg = run_config(ctx, sim, None, name, None, case_name, None, None, None, None, None)
            if cond is not None:
                cfg = overlay_conditions(reg, cfg, cond, conditions or "--wind/--fc")
            if case is not None and cfg.case.name != case.name:
                raise ConfigError("controllers and agents must be evaluated on the same case")
            case = cfg.case
            _check_reference_case(reference, suite, case.name, f"--controller {name} flies case {case.name}")
            names = runlib.check_scenarios(reg, cfg, scenarios)
            ev = _eval_config(cfg, trials, noise, workers)
            prog.phase(f"evaluation of {name}", total=len(names) * len(ev.levels) * ev.trials,
                       eta_after=_first_wave(ev, len(names) * len(ev.levels)))
            ctrl_cfg = cfg.component("controller")[1]
            if agent_cfg is not None:
                ctrl_cfg = runlib.beside_agent(ctrl_cfg, agent_cfg)
            used[name] = eval_seed if eval_seed is not None else (agent_cfg or cfg).seed + runlib.EVAL_SEED_OFFSET
            res = runlib.evaluate_controller(reg, cfg, name, ctrl_cfg, names, ev, used[name],
                                             sim=cfg.component("sim"),
                                             on_batch=prog.evaluation)
            results[name] = {**res, "simulator": cfg.component("sim")[0], "flight_controller": cfg.vehicle.fc}
    for key, res in results.items():
        res["eval_seed"] = used[key]
    payload = results[next(iter(results))] if len(results) == 1 else {"results": results}
    payload = {**payload, **runlib.provenance()} if len(results) == 1 else {**payload, **runlib.provenance()}
    if reference is not None:
        payload["reference"] = {"suite": suite, **reference}
    if out:
        write_results(Path(out), payload)
    if as_json:
        print_json(payload)
    else:
        print_eval_table(results, case)
        if reference is not None:
            print_reference_table(results, reference)


def _check_reference_case(reference: dict[str, Any] | None, suite: str | None, case: str, what: str) -> None:
    if reference is not None and case != reference["case"]:
        raise ConfigError(f"suite {suite} is the paper's case {reference['case']}, but {what}: evaluate a "
                          f"{reference['case']} run, or pass --case {reference['case']} with --controller")


def print_reference_table(results: dict[str, Any], reference: dict[str, Any]) -> None:
    """Success per cell: the reference's (agent, PI, their trials) beside every evaluated result's."""
    from rich.table import Table

    from .common import print_table

    table = Table(title=f"success [%] beside {reference['source']}")
    table.add_column("scenario")
    table.add_column("paper agent", justify="right")
    table.add_column("paper PI", justify="right")
    for name in results:
        table.add_column(name, justify="right")
    for cell, ref in reference["cells"].items():
        row = [cell, f"{100 * ref['agent']['success']:.0f} ({ref['agent']['trials']} trials)",
               f"{100 * ref['pi']['success']:.0f} ({ref['pi']['trials']} trials)"]
        for res in results.values():
            rates = (res.get("success_rate") or {}).get(cell) or {}
            row.append(" / ".join(f"{100 * v:.1f}" for v in rates.values()) if rates else "-")
        table.add_row(*row)
    print_table(table)


def _first_wave(ev: Any, cells: int) -> int:
    """Trials of the cells the workers fly at once: progress shows an ETA once as many are done."""
    return min(ev.workers, cells) * ev.trials if ev.workers > 1 else 0


def _sim_pair(reg: Any, name: str) -> tuple[str, Any]:
    return name, reg.get("simulator", name).config_type()


def _conditions(path: str | None, wind_m_s: float | None, wind_dir_deg: float | None,
                gusts: bool, suite: str | None = None) -> dict[str, Any] | None:
    """A suite's scenarios, a conditions file's tables and the wind flags laid over them (None: none given)."""
    from ..evaluation.suites import load_suite
    from ..tables import load_toml

    data = load_toml(path) if path else {}
    if suite is not None:
        if "scenarios" in data.get("eval", {}):
            raise ConfigError("--suite and [[eval.scenarios]] in --config both list scenarios; use one")
        data.setdefault("eval", {})["scenarios"] = load_suite(suite)
    if wind_m_s is None and (wind_dir_deg is not None or gusts):
        raise ConfigError("--wind-direction and --gusts need --wind SPEED (the turbulence scales with the mean wind; "
                          "set gust_sigma_m_s in [vehicle.disturbance.wind] for gusts in calm air)")
    if wind_m_s is not None:
        wind = data.setdefault("vehicle", {}).setdefault("disturbance", {}).setdefault("wind", {})
        wind["speed_m_s"] = wind_m_s
        if wind_dir_deg is not None:
            wind["direction_deg"] = wind_dir_deg
        if gusts:
            wind["gusts"] = "dryden"
    return data if (path or wind_m_s is not None or suite is not None) else None


def _eval_config(cfg: Any, trials: int, noise: str | None, workers: int | str | None = None) -> Any:
    import dataclasses

    return dataclasses.replace(cfg.eval, trials=trials, batch=min(cfg.eval.batch, trials),
                               noise=cfg.eval.noise if noise is None else noise, workers=resolve_workers(workers, trials))


