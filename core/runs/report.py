"""Reports of run folders: the paper's figures as PNGs and one Markdown page with the numbers.

:func:`build_report` reads one or more run folders (``landing run`` output) and writes, into
the run folder or ``out``: the accumulated reward per episode with the curriculum-step
boundaries (per run and seed), success rates per scenario with mean and standard deviation
over seeds, landing trajectories re-run with the selected agent, the paper's two
hyper-parameter figures (theta_max over a_mp,max for several k_a; f_ag over omega_mp for several
k_man) and the state-action visit counts per curriculum step; then ``report.md`` (embedding
the PNGs) and ``report.json`` (the same numbers for scripts).

The figures are drawn in :mod:`.plots` and the run folders read by :mod:`.rundata`; this
module computes the numbers and writes the Markdown page.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from ..artifacts import atomic_write_text, write_json
from ..errors import ConfigError
from .factories import scenarios_of
from .plots import (
    DECK_WINDOW_S,
    Plot,
    deck_heaves,
    plot_agent_frequency,
    plot_deck_heave,
    plot_rewards,
    plot_success,
    plot_theta_max,
    plot_trajectories,
    plot_trajectories_3d,
    plot_visits,
)
from ..types import PlatformGeometry
from .rundata import RunData, load_run, record_trajectories, success_table, visit_stats
from .touchdown_plots import md_touchdown, plot_approach, plot_touchdown_scatter, touchdown_metrics, touchdowns_of

__all__ = ["Report", "build_report"]


@dataclass(frozen=True)
class Report:
    out: Path
    markdown: Path
    plots: dict[str, Plot] = field(default_factory=dict)
    numbers: dict[str, Any] = field(default_factory=dict)


# --------------------------------------------------------------------------- the page
def _md_table(header: list[str], rows: list[list[Any]]) -> list[str]:
    return (["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
            + ["| " + " | ".join(str(c) for c in row) + " |" for row in rows] + [""])


def _md_success(numbers: dict[str, Any]) -> list[str]:
    scen = numbers["scenarios"]
    cells = {(x["group"], x["source"], x["noise"], x["scenario"]): x for x in numbers["success"]}
    rows = []
    for key in dict.fromkeys(k[:3] for k in cells):
        n = max(x["n_seeds"] for k, x in cells.items() if k[:3] == key)
        rates = [cells.get((*key, s)) for s in scen]
        rows.append([*key, n, *(f"{100 * c['mean']:.0f} +- {100 * c['std']:.0f}" if c else "" for c in rates)])
    return _md_table(["group", "source", "noise", "n"] + scen, rows)


def _md_over_seeds(runs: list[dict[str, Any]]) -> list[str]:
    """Every seed, not only the run's agent: min / mean / max success over the seeds [%]."""
    lines: list[str] = []
    for r in runs:
        st = r.get("over_seeds")
        if not st:
            continue
        n = st.get("evaluation_trials_per_seed")
        lines += [f"## Every seed of {r['label']} (method {r['method']})", "",
                  f"Success over the {len(st['seeds'])} seeds, min / mean / max in %: validation, and the final "
                  f"evaluation's streams ({n} landings per cell and seed). Validation mean over cells: "
                  + " / ".join(f"{100 * st['validation_mean'][k]:.1f}" for k in ("min", "mean", "max")) + ".", ""]
        rows = []
        for scen, levels in st["validation"].items():
            for level, v in levels.items():
                e = st.get("evaluation", {}).get(scen, {}).get(level)
                rows.append([scen, level, " / ".join(f"{100 * v[k]:.0f}" for k in ("min", "mean", "max")),
                             " / ".join(f"{100 * e[k]:.0f}" for k in ("min", "mean", "max")) if e else ""])
        lines += _md_table(["scenario", "noise", "validation", "evaluation"], rows)
    return lines


def markdown(title: str, numbers: dict[str, Any], plots: dict[str, Plot], out: Path) -> str:
    """The report page: numbers as tables, plots embedded by path relative to the page."""
    def img(key: str, alt: str) -> list[str]:
        return [f"![{alt}]({os.path.relpath(plots[key].path, out)})", ""] if key in plots else []

    prov, runs = numbers["provenance"], numbers["runs"]
    lines = [f"# {title}", "", f"Written by landing {prov['landing_version']} (git {prov['git'] or 'unknown'}) on "
             f"{prov['machine']}, Python {prov['python']}.", "", "## Runs", ""]
    lines += _md_table(["run", "case", "method", "curriculum", "simulator", "agent (seed)", "trained with"],
                       [[r["label"], r["case"], r.get("method", "paper"), r["curriculum"], r["simulator"],
                         r["selected_seed"],
                         f"landing {r['provenance']['landing_version']} git {r['provenance']['git']}"] for r in runs])
    lines += _md_over_seeds(runs)
    lines += ["## Training: episodes per curriculum step", "", "Red lines in the reward plots mark the end of a "
              "curriculum step; the blue curve is the mean over the end-of-step window.", ""]
    lines += _md_table(["run", "seed", "episodes per completed step", "total"],
                       [[r["label"], s, ", ".join(map(str, v)), sum(v)] for r in runs
                        for s, v in r["episodes_per_step"].items()])
    for r in runs:
        lines += img(f"reward:{r['label']}", f"accumulated reward per episode, {r['label']}")
    lines += ["## Success rates", "", "Mean +- standard deviation (population, over seeds) in %; n = seeds.", ""]
    lines += _md_success(numbers) + img("success", "success rates per scenario")
    if any("trajectories" in r for r in runs):
        lines += ["## Landing trajectories", "", "Vehicle (solid) and platform (dashed) positions in the world "
                  "frame, re-run noiselessly with the selected agent.", ""]
    for r in runs:
        if "trajectories" in r:
            t = r["trajectories"]
            ends = "; ".join(f"trial {i + 1} {e} at {x:.1f} s" for i, (e, x) in enumerate(zip(t["end"],
                                                                                             t["end_time_s"])))
            lines += [f"{r['label']}, seed {t['seed']}, {t['scenario']}: {ends}", ""]
            lines += img(f"trajectory:{r['label']}", f"landing trajectories, {r['label']}")
            lines += img(f"trajectory3d:{r['label']}", f"landing trajectories in 3-D, {r['label']}")
            lines += img(f"deck:{r['label']}", f"deck heave and vehicle height over the last 10 s, {r['label']}")
    lines += md_touchdown(runs)
    for r in runs:
        lines += img(f"touchdown:{r['label']}", f"touchdown scatter, {r['label']}")
        lines += img(f"approach:{r['label']}", f"the last two seconds before contact, {r['label']}")
    lines += ["## Hyper-parameters", "", "theta_max = atan(k_a a_mp,max / g) and f_ag = 4 n_theta k_man "
              "omega_mp / (2 pi); the points are the cases of these runs.", ""]
    lines += img("theta_max", "theta_max over a_mp,max") + img("f_ag", "f_ag over omega_mp")
    lines += ["## State-action visits", "", "Per curriculum step: pairs (state x action), unvisited pairs and "
              "the most visited states with the action tried most there. In the sequential curriculum a new "
              "step's counts start as a copy of the previous step's (as in the authors' implementation).", ""]
    for r in runs:
        lines += _md_table(["run", "seed", "step", "pairs", "unvisited", "visits", "most visited states (share)"],
                           [[r["label"], s, v["step"], v["pairs"], v["unvisited"], v["visits"],
                             "; ".join(f"{t['state']} ({100 * t['share']:.0f}%, mostly {t['action']})"
                                       for t in v["top_states"])]
                            for s, steps in r["visits"].items() for v in steps])
        lines += img(f"visits:{r['label']}", f"state visits per curriculum step, {r['label']}")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- the report
def _slug(label: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in label)


def _run_numbers(r: RunData) -> dict[str, Any]:
    source = r.evaluation or r.summary or {}
    return {"label": r.label, "path": str(r.path), "case": r.group[0], "curriculum": r.group[1],
            "simulator": r.group[2], "selected_seed": r.selected_seed,
            "method": r.config.train.method.value, "over_seeds": (r.summary or {}).get("over_seeds"),
            "episodes_per_step": {str(s): v for s, v in r.completed_steps.items()},
            "visits": {str(s): visit_stats(r, s) for s in sorted(r.episodes)},
            "provenance": {k: source.get(k) for k in ("landing_version", "git", "machine")}}


def build_report(registry: Any, run_dirs: list[str | os.PathLike[str]],
                 out: str | os.PathLike[str] | None = None, *, trials: int = 3, scenario: str | None = None,
                 title: str | None = None, on_phase: Callable[..., None] | None = None,
                 on_batch: Callable[[str, str, int], None] | None = None) -> Report:
    """Write every plot, ``report.md`` and ``report.json`` for the runs; ``out`` defaults to the
    run folder (one run). ``trials`` landings per run are re-run for the trajectory plot (0: none);
    ``on_phase(name, total=trials)`` / ``on_batch(scenario, level, n)`` report them (progress)."""
    if not run_dirs:
        raise ConfigError("report: give at least one run folder")
    if out is None:
        if len(run_dirs) > 1:
            raise ConfigError(f"report over {len(run_dirs)} runs: pass --out DIR for the report folder")
        out = run_dirs[0]
    if trials < 0:
        raise ConfigError(f"report: trials = {trials} must be >= 0")
    names = [Path(d).name for d in run_dirs]
    runs = [load_run(registry, d, n if names.count(n) == 1 else f"{n}-{i}")
            for i, (d, n) in enumerate(zip(run_dirs, names))]
    if scenario is not None and trials:
        for r in runs:
            scenarios_of(registry, r.config, [scenario])  # raises with the valid names before any write
    out = Path(out)  # created only once every run folder has been read
    out.mkdir(parents=True, exist_ok=True)
    plots: dict[str, Plot] = {}
    numbers: dict[str, Any] = {"runs": [], "success": success_table(runs)}
    for r in runs:
        slug = _slug(r.label)
        if r.episodes:  # a tabular agent's episode log and visit counts (a deep agent has curve_<seed>.csv)
            plots[f"reward:{r.label}"] = plot_rewards(r, out / f"reward_{slug}.png")
            seed = r.selected_seed if r.selected_seed in r.episodes else min(r.episodes)
            plots[f"visits:{r.label}"] = plot_visits(r, seed, out / f"visits_{slug}.png")
        entry = _run_numbers(r)
        if trials:
            if on_phase is not None:
                on_phase(f"trajectories of {r.label}", total=trials)
            rec = record_trajectories(registry, r, trials, scenario)
            if on_batch is not None:
                on_batch(rec["scenario"], "noiseless", trials)
            plots[f"trajectory:{r.label}"] = plot_trajectories(
                rec, f"{r.label}: seed {rec['seed']}, scenario {rec['scenario']}, noiseless",
                out / f"trajectory_{slug}.png")
            plots[f"trajectory3d:{r.label}"] = plot_trajectories_3d(
                rec, f"{r.label}: seed {rec['seed']}, scenario {rec['scenario']}, noiseless",
                out / f"trajectory3d_{slug}.png")
            entry["trajectories"] = {"scenario": rec["scenario"], "seed": rec["seed"], "end": rec["end"],
                                     "end_time_s": rec["end_time_s"].tolist()}
            if deck_heaves(rec):
                top = PlatformGeometry(size_xy_m=r.config.case.platform_size_m).top_height_m
                plots[f"deck:{r.label}"] = plot_deck_heave(
                    rec, f"{r.label}: seed {rec['seed']}, scenario {rec['scenario']}, noiseless: the last "
                    f"{DECK_WINDOW_S:g} s", out / f"deck_{slug}.png", top)
        by_controller = touchdowns_of(r)
        if by_controller:
            plots[f"touchdown:{r.label}"] = plot_touchdown_scatter(
                by_controller, out / f"touchdown_{slug}.png", f"{r.label}: touchdowns (offset vs speed, by outcome)")
            plots[f"approach:{r.label}"] = plot_approach(
                by_controller, out / f"approach_{slug}.png", f"{r.label}: the last two seconds before contact")
            entry["touchdown"] = touchdown_metrics(r)
        numbers["runs"].append(entry)
    scenarios = list(dict.fromkeys(s.name for r in runs for s in r.config.eval_scenarios))
    plots["success"] = plot_success(numbers["success"], scenarios, out / "success.png")
    cases = list({r.config.case.name: r.config.case for r in runs}.values())
    plots["theta_max"] = plot_theta_max(cases, out / "theta_max.png")
    plots["f_ag"] = plot_agent_frequency(cases, out / "agent_frequency.png")
    from .factories import provenance

    numbers.update(provenance=provenance(), scenarios=scenarios)
    md = out / "report.md"
    atomic_write_text(md, markdown(title or f"Report: {', '.join(r.label for r in runs)}", numbers, plots, out))
    write_json(out / "report.json", numbers)
    return Report(out=out, markdown=md, plots=plots, numbers=numbers)
