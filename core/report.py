"""Reports of run folders: the paper's figures as PNGs and one Markdown page with the numbers.

:func:`build_report` reads one or more run folders (``landing run`` output) and writes, into
the run folder or ``out``: the accumulated reward per episode with the curriculum-step
boundaries (per run and seed), success rates per scenario with mean and standard deviation
over seeds, landing trajectories re-run with the selected agent, the paper's two
hyper-parameter figures (theta_max over a_mp,max for several k_a; f_ag over omega_mp for several
k_man) and the state-action visit counts per curriculum step; then ``report.md`` (embedding
the PNGs) and ``report.json`` (the same numbers for scripts).

Every plotting function returns a :class:`Plot` whose ``data`` is read back from the drawn
matplotlib artists, so what a test checks is what the PNG shows.
"""

from __future__ import annotations

import csv
import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .artifacts import RunDir, atomic_write_text, read_json, write_json
from .case import TrainingCase, agent_frequency_hz, theta_max_rad
from .config import RunConfig, load_run_config, load_toml
from .errors import ArtifactError, ConfigError

__all__ = ["Plot", "RunData", "Report", "load_run", "build_report", "success_table", "visit_stats",
           "record_trajectories", "plot_rewards", "plot_success", "plot_trajectories", "plot_theta_max",
           "plot_agent_frequency", "plot_visits"]

K_A_VALUES = (1.0, 2.0, 3.0, 4.0)  # the paper's figure sweeps k_a around its choice of 3
K_MAN_VALUES = (5.0, 10.0, 15.0, 20.0)  # ... and k_man around its choice of 15
CELL = ("-", "0", "+")  # discrete cells of p_d, v_d, a_d: below the goal, in it, above it
ACTIONS = ("+dtheta", "-dtheta", "hold")  # agent actions 0, 1, 2: the pitch set-point index +1, -1, 0


@dataclass(frozen=True)
class Plot:
    """One PNG and what it shows: per axes its title, axis labels and the drawn artists by gid."""

    path: Path
    data: list[dict[str, Any]]


@dataclass(frozen=True)
class RunData:
    """What the report needs from one run folder (missing artifacts are None)."""

    path: Path
    label: str
    config: RunConfig
    episodes: dict[int, dict[str, np.ndarray]]  # seed -> column -> values, in episode order
    completed_steps: dict[int, list[int]]  # seed -> episodes of each completed curriculum step
    summary: dict[str, Any] | None
    validation: dict[str, Any] | None
    evaluation: dict[str, Any] | None

    @property
    def selected_seed(self) -> int:
        """The seed validation selected; before validation, the first trained seed."""
        for src in (self.summary, self.validation):
            if src and src.get("selected_seed") is not None:
                return int(src["selected_seed"])
        return min(self.episodes) if self.episodes else self.config.seed

    @property
    def group(self) -> tuple[str, str, str]:
        """Runs of one group differ only in their seeds: mean and std are taken over a group."""
        return self.config.case.name, self.config.train.curriculum.value, self.config.component("sim")[0]


@dataclass(frozen=True)
class Report:
    out: Path
    markdown: Path
    plots: dict[str, Plot] = field(default_factory=dict)
    numbers: dict[str, Any] = field(default_factory=dict)


# --------------------------------------------------------------------------- reading runs
def _read_episodes(path: Path) -> dict[int, dict[str, np.ndarray]]:
    if not path.exists():
        raise ArtifactError(f"{path} not found; report needs a trained run folder "
                            f"('landing run' or 'landing train')")
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    out: dict[int, dict[str, np.ndarray]] = {}
    for seed in sorted({int(r["seed"]) for r in rows}):
        mine = sorted((r for r in rows if int(r["seed"]) == seed), key=lambda r: int(r["episode"]))
        out[seed] = {"episode": np.array([int(r["episode"]) for r in mine]),
                     "curriculum_step": np.array([int(r["curriculum_step"]) for r in mine]),
                     "return": np.array([float(r["return"]) for r in mine])}
    return out


def load_run(registry: Any, path: str | os.PathLike[str], label: str | None = None) -> RunData:
    """Read a run folder: config, episode log, checkpoint and whichever results exist."""
    rd = RunDir(path)
    cfg = load_run_config(registry, load_toml(rd.config), {}, {})
    episodes = _read_episodes(rd.episodes)
    files = (("summary", rd.summary), ("validation", rd.validation), ("evaluation", rd.evaluation))
    opt = {k: read_json(p, k) if p.exists() else None for k, p in files}
    if rd.progress.exists():  # the checkpoint knows which steps ended (the log cannot tell for the last one)
        progress = read_json(rd.progress, "checkpoint")["progress"]
        steps = {int(p["seed"]): list(p["episodes_per_step"]) for p in progress}
    else:  # no checkpoint: a step ended when a later one began
        steps = {s: [int((e["curriculum_step"] == k).sum()) for k in range(int(e["curriculum_step"].max()))]
                 for s, e in episodes.items() if len(e["curriculum_step"])}
    return RunData(path=rd.path, label=label or rd.path.name, config=cfg, episodes=episodes,
                   completed_steps=steps, **opt)


# --------------------------------------------------------------------------- numbers
def _group_labels(runs: list[RunData]) -> dict[tuple[str, str, str], str]:
    """Short group names: only the parts (case, curriculum, simulator) that differ between runs."""
    groups = list(dict.fromkeys(r.group for r in runs))
    varying = [i for i in range(3) if len({g[i] for g in groups}) > 1] or [0]
    return {g: " / ".join(g[i] for i in varying) for g in groups}


def success_table(runs: list[RunData]) -> list[dict[str, Any]]:
    """Success rate per group, source, noise level and scenario: mean and std over seeds.

    Sources: ``evaluation`` (each run's selected seed on the final trials) and ``validation``
    (every trained seed on the validation trials). The std is the population std (ddof 0) of the seeds' rates.
    """
    labels = _group_labels(runs)
    samples: dict[tuple[str, str, str, str], list[tuple[int, float]]] = {}
    for r in runs:
        g = labels[r.group]
        if r.evaluation:
            for scen, levels in r.evaluation["success_rate"].items():
                for level, rate in levels.items():
                    samples.setdefault((g, "evaluation", level, scen), []).append((int(r.evaluation["seed"]),
                                                                                    rate))
        if r.validation:
            for seed, res in r.validation["seeds"].items():
                for scen, levels in res["success_rate"].items():
                    # earlier validation.json files held one (noiseless) rate per scenario
                    for level, rate in (levels.items() if isinstance(levels, dict) else [("noiseless", levels)]):
                        samples.setdefault((g, "validation", level, scen), []).append((int(seed), rate))
    return [{"group": g, "source": src, "noise": level, "scenario": scen, "n_seeds": len(v),
             "seeds": [s for s, _ in v], "rates": [x for _, x in v],
             "mean": float(np.mean([x for _, x in v])), "std": float(np.std([x for _, x in v]))}
            for (g, src, level, scen), v in samples.items()]


def _visits(run: RunData, seed: int) -> np.ndarray:
    path = RunDir(run.path).tables(seed)
    try:
        with np.load(path) as data:
            return np.asarray(data["visits"])
    except FileNotFoundError:
        raise ArtifactError(f"{path} not found; the run folder lacks the tables of seed {seed}") from None


def _state_name(p: int, v: int, a: int, i_theta: int, case: TrainingCase) -> str:
    pitch = np.degrees(case.pitch_grid_rad[i_theta])
    return f"p{CELL[p]} v{CELL[v]} a{CELL[a]} theta{pitch:+.1f}deg"


def visit_stats(run: RunData, seed: int, top: int = 3) -> list[dict[str, Any]]:
    """Per curriculum step: state-action pairs, unvisited pairs and the most visited states."""
    visits = _visits(run, seed)  # (step, p_d, v_d, a_d, i_theta, action)
    out = []
    for k in range(visits.shape[0]):
        v = visits[k]
        per_state = v.sum(axis=-1)
        total = float(per_state.sum())
        order = np.argsort(per_state, axis=None)[::-1][:top]
        pairs = v.reshape(-1, v.shape[-1])
        tops = [{"state": _state_name(*np.unravel_index(i, per_state.shape), run.config.case),
                 "visits": int(per_state.flat[i]), "share": float(per_state.flat[i] / total),
                 "action": ACTIONS[int(pairs[i].argmax())]}  # the action tried most there
                for i in order if per_state.flat[i] > 0]
        out.append({"step": k, "pairs": int(v.size), "unvisited": int((v == 0).sum()), "visits": int(total),
                    "top_states": tops})
    return out


def record_trajectories(registry: Any, run: RunData, trials: int, scenario: str | None = None,
                        seed: int | None = None) -> dict[str, Any]:
    """Re-run ``trials`` noiseless evaluation landings of a run's agent, recording the states.

    Returns ``time_s`` (steps,), ``trajectory`` (steps, trials, 6: vehicle xyz, platform xyz, world
    frame, m), per-trial ``end_time_s``, ``end`` (reason names) and ``success``, and ``scenario``.
    """
    from . import run as runlib
    from .evaluation import NOISE_LEVELS, AgentController, run_trials, trial_seed
    from .reward import End
    from .types import PlatformGeometry

    cfg, disc, agent, seed = runlib.load_agent(registry, run.path, seed if seed is not None else run.selected_seed)
    case = cfg.case
    scenario = scenario or default_scenario(case)
    scen = case.scenario(scenario)
    vehicle = cfg.eval.vehicle
    noiseless = dataclasses.replace(vehicle.observer, **NOISE_LEVELS["noiseless"])
    vconfig = dataclasses.replace(vehicle, observer=noiseless)
    make_motion, make_sim = runlib.motion_factory(registry, case), runlib.simulator_factory(registry, cfg, case)
    out = run_trials(lambda n: AgentController(agent, disc, case, n), make_sim, lambda n: make_motion(scen, n),
                     case, runlib.VEHICLE,
                     PlatformGeometry(size_xy_m=case.platform_size_m), vconfig, trials,
                     trial_seed(cfg.seed + runlib.EVAL_SEED_OFFSET, scenario, "noiseless", 0), record=True)
    traj = out["trajectory"]
    # row i is recorded after agent step i + 1, which follows the settling intervals of the reset
    settle = max(1, int(round(vconfig.settle_s * case.f_ag_hz)))
    return {"scenario": scenario, "seed": seed, "time_s": (settle + 1 + np.arange(len(traj))) / case.f_ag_hz,
            "trajectory": traj, "end_time_s": out["time_s"], "success": out["success"],
            "end": [End(int(e)).name.lower() for e in out["end"]]}


def default_scenario(case: TrainingCase) -> str:
    """The scenario of the training motion (rpm at v_mp), else the case's last rpm scenario."""
    names = [s.name for s in case.scenarios]
    train = f"rpm{case.v_mp_m_s:g}"
    return train if train in names else [n for n in names if n.startswith("rpm")][-1]


# --------------------------------------------------------------------------- plotting
def _figure(rows: int, cols: int, size: tuple[float, float]) -> Any:
    # A bare Figure with its own Agg canvas: no pyplot global state, safe in worker threads.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=False)
    return fig, axes


def _drawn(fig: Any) -> list[dict[str, Any]]:
    """Read the figure back: lines, bars, error bars and images grouped by their gid."""
    out = []
    for ax in fig.axes:
        if not ax.get_title() and not ax.get_xlabel():  # colour bars
            continue
        d: dict[str, Any] = {"title": ax.get_title(), "xlabel": ax.get_xlabel(), "ylabel": ax.get_ylabel(),
                             "lines": {}, "bars": {}, "errorbars": {}, "images": []}
        for ln in ax.get_lines():
            if ln.get_gid():
                d["lines"].setdefault(ln.get_gid(), []).append((np.asarray(ln.get_xdata(), float),
                                                                 np.asarray(ln.get_ydata(), float)))
        for p in ax.patches:
            if p.get_gid():
                d["bars"].setdefault(p.get_gid(), []).append((p.get_x() + p.get_width() / 2, p.get_height()))
        for c in ax.collections:
            if c.get_gid():  # error bars: one vertical segment (x, lo) - (x, hi) per bar
                d["errorbars"].setdefault(c.get_gid(), []).extend(
                    (s[0][0], (s[0][1] + s[1][1]) / 2, (s[1][1] - s[0][1]) / 2) for s in c.get_segments())
        d["images"] = [np.asarray(im.get_array()) for im in ax.images]
        out.append(d)
    return out


def _save(fig: Any, path: Path) -> Plot:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    fig.savefig(tmp, dpi=110, format="png")
    os.replace(tmp, path)
    return Plot(path, _drawn(fig))


def plot_rewards(run: RunData, path: Path) -> Plot:
    """Accumulated reward per training episode, one panel per seed; red lines end curriculum steps."""
    seeds = sorted(run.episodes)
    fig, axes = _figure(len(seeds), 1, (9, 2.6 * len(seeds) + 0.6))
    window = run.config.train.success_window
    for ax, seed in zip(axes[:, 0], seeds):
        e = run.episodes[seed]
        ax.plot(e["episode"], e["return"], lw=0.6, color="0.55", gid="return", label="episode return")
        if len(e["return"]) >= 2:
            w = min(window, len(e["return"]))
            mean = np.convolve(e["return"], np.ones(w) / w, mode="valid")
            ax.plot(e["episode"][w - 1:], mean, lw=1.4, color="tab:blue", gid="return_mean",
                    label=f"mean of the last {w} episodes")
        ends = np.cumsum(run.completed_steps.get(seed, []))
        for k, x in enumerate(ends):
            ax.axvline(x - 0.5, color="red", lw=1.0, gid="boundary",
                       label="end of a curriculum step" if k == 0 else None)
        ax.set_title(f"{run.label}: seed {seed} ({run.config.train.curriculum.value}, "
                     f"{len(ends)} of {run.config.case.n_steps} curriculum steps completed)")
        ax.set_xlabel("training episode (all curriculum steps) [-]")
        ax.set_ylabel("accumulated reward per episode [-]")
        ax.legend(loc="lower right", fontsize=7)
    return _save(fig, path)


def plot_success(table: list[dict[str, Any]], scenarios: list[str], path: Path) -> Plot:
    """Bars: mean success rate over seeds per scenario and group; error bars: std; dots: seeds."""
    panels = list(dict.fromkeys((r["source"], r["noise"]) for r in table)) or [("evaluation", "noiseless")]
    groups = list(dict.fromkeys(r["group"] for r in table))
    fig, axes = _figure(len(panels), 1, (max(7.0, 1.3 * len(scenarios) * max(1, len(groups)) ** 0.5),
                                         3.2 * len(panels)))
    width = 0.8 / max(1, len(groups))
    for ax, (src, level) in zip(axes[:, 0], panels):
        rows = {(r["group"], r["scenario"]): r for r in table if (r["source"], r["noise"]) == (src, level)}
        for gi, g in enumerate(groups):
            xs, means, stds, dots = [], [], [], []
            for si, scen in enumerate(scenarios):
                r = rows.get((g, scen))
                if r is not None:
                    x = si - 0.4 + width * (gi + 0.5)
                    xs.append(x), means.append(100 * r["mean"]), stds.append(100 * r["std"])
                    dots += [(x, 100 * v) for v in r["rates"]]
            bars = ax.bar(xs, means, width * 0.9, label=g, color=f"C{gi}", alpha=0.75)
            for b in bars:
                b.set_gid("mean")
            eb = ax.errorbar(xs, means, yerr=stds, fmt="none", ecolor="0.25", capsize=3)
            eb.lines[2][0].set_gid("std")
            if dots:
                ax.plot(*zip(*dots), "o", ms=3, color="k", gid="seed")
        what = "selected seed of each run" if src == "evaluation" else "every trained seed"
        ax.set_title(f"{src} ({level}; {what}): mean and std over seeds")
        ax.set_xticks(range(len(scenarios)), scenarios)
        ax.set_xlabel("evaluation scenario (platform motion; rpmV = rectilinear periodic at V m/s)")
        ax.set_ylabel("success rate [%]")
        ax.set_ylim(0, 105)
        if groups:
            ax.legend(fontsize=7, loc="upper right")
        else:
            ax.text(0.5, 0.5, "no validation or evaluation results in these runs yet", ha="center",
                    transform=ax.transAxes)
    return _save(fig, path)


def plot_trajectories(rec: dict[str, Any], title: str, path: Path) -> Plot:
    """x, y, z of vehicle (solid) and platform (dashed) over time per trial, plus the top view."""
    fig, axes = _figure(2, 2, (10, 6.5))
    t, traj = rec["time_s"], rec["trajectory"]
    panels = [(axes[0, 0], 0, "x"), (axes[0, 1], 1, "y"), (axes[1, 0], 2, "z")]
    for j in range(traj.shape[1]):
        live = t <= rec["end_time_s"][j] + 1e-9  # after its end a trial is still simulated, not shown
        c = f"C{j}"
        outcome = f"trial {j + 1}: {rec['end'][j]} at {rec['end_time_s'][j]:.1f} s"
        for ax, i, name in panels:
            ax.plot(t[live], traj[live, j, i], color=c, gid="vehicle", label=outcome if i == 0 else None)
            ax.plot(t[live], traj[live, j, 3 + i], color=c, ls="--", gid="platform")
        top = axes[1, 1]
        top.plot(traj[live, j, 0], traj[live, j, 1], color=c, gid="vehicle")
        top.plot(traj[live, j, 3], traj[live, j, 4], color=c, ls="--", gid="platform")
        if live.any():
            top.plot(traj[live, j, 0][-1:], traj[live, j, 1][-1:], "o" if rec["success"][j] else "x", color=c)
    for ax, _, name in panels:
        ax.set_title(f"{name} position (solid: vehicle, dashed: platform)")
        ax.set_xlabel("time since reset [s]")
        ax.set_ylabel(f"{name} (world frame, ENU) [m]")
    axes[0, 0].legend(fontsize=7)
    axes[1, 1].set_title("top view (o: landed on the platform, x: failed)")
    axes[1, 1].set_xlabel("x (world) [m]")
    axes[1, 1].set_ylabel("y (world) [m]")
    axes[1, 1].set_aspect("equal", adjustable="datalim")
    fig.suptitle(title)
    return _save(fig, path)


def _hparam_plot(path: Path, title: str, x: np.ndarray, curves: dict[str, np.ndarray], gid: str,
                 points: list[tuple[str, float, float]], xlabel: str, ylabel: str) -> Plot:
    fig, axes = _figure(1, 1, (6.5, 4.2))
    ax = axes[0, 0]
    for label, y in curves.items():
        ax.plot(x, y, gid=gid, label=label)
    for name, px, py in points:  # the cases of the reported runs
        ax.plot([px], [py], "ko", gid="case")
        ax.annotate(name, (px, py), fontsize=7, xytext=(4, -10), textcoords="offset points")
    ax.set_title(title)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=7)
    return _save(fig, path)


def plot_theta_max(cases: list[TrainingCase], path: Path) -> Plot:
    """The paper's theta_max = atan(k_a a_mp,max / g) over a_mp,max for several k_a."""
    a = np.linspace(0.0, max(3.0, 1.2 * max(c.a_mp_max_m_s2 for c in cases)), 200)
    curves = {f"k_a = {k:g}": np.degrees(theta_max_rad(a, k))
              for k in sorted({*K_A_VALUES, *(c.k_a for c in cases)})}
    points = [(c.name, c.a_mp_max_m_s2, float(np.degrees(c.theta_max_rad))) for c in cases]
    return _hparam_plot(path, "maximum pitch angle theta_max", a, curves, "k_a", points,
                        "maximum platform acceleration a_mp,max [m/s^2]", "theta_max [deg]")


def plot_agent_frequency(cases: list[TrainingCase], path: Path) -> Plot:
    """The paper's f_ag = 4 n_theta k_man omega_mp / (2 pi) over omega_mp for several k_man."""
    w = np.linspace(0.0, max(1.5, 1.2 * max(c.omega_mp_rad_s for c in cases)), 200)
    n_theta = cases[0].n_theta
    curves = {f"k_man = {k:g}": agent_frequency_hz(w, n_theta, k)
              for k in sorted({*K_MAN_VALUES, *(c.k_man for c in cases)})}
    points = [(c.name, c.omega_mp_rad_s, c.f_ag_hz) for c in cases]
    return _hparam_plot(path, f"agent frequency f_ag (n_theta = {n_theta})", w, curves, "k_man", points,
                        "platform angular frequency omega_mp [rad/s]", "f_ag [Hz]")


def plot_visits(run: RunData, seed: int, path: Path) -> Plot:
    """Visits per discrete state (rows: p_d v_d a_d, columns: pitch set-point) per curriculum step."""
    visits = _visits(run, seed).sum(axis=-1)  # over actions
    case = run.config.case
    steps = visits.shape[0]
    fig, axes = _figure(1, steps, (2.0 * steps + 1.5, 7.5))
    rows = [f"p{CELL[p]} v{CELL[v]} a{CELL[a]}" for p in range(3) for v in range(3) for a in range(3)]
    vmax = np.log10(1 + visits.max()) or 1.0
    im = None
    for k, ax in enumerate(axes[0]):
        v = visits[k].reshape(27, -1)
        im = ax.imshow(np.log10(1 + v), aspect="auto", cmap="viridis", vmin=0, vmax=vmax,
                       interpolation="nearest")
        ax.set_title(f"step {k}: {int((v == 0).sum())} of {v.size} states unvisited", fontsize=8)
        ax.set_xticks(range(v.shape[1]), [f"{x:.0f}" for x in np.degrees(case.pitch_grid_rad)], fontsize=6)
        ax.set_xlabel("pitch set-point [deg]", fontsize=8)
        ax.set_yticks(range(27), rows if k == 0 else [""] * 27, fontsize=6)
        ax.set_ylabel("state (p_d v_d a_d: - below, 0 in, + above the goal)" if k == 0 else "", fontsize=8)
    cb = fig.colorbar(im, ax=axes[0].tolist(), shrink=0.6)
    cb.set_label("log10(1 + visits), summed over the 3 actions")
    fig.suptitle(f"{run.label}, seed {seed}: state visits per curriculum step")
    return _save(fig, path)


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


def markdown(title: str, numbers: dict[str, Any], plots: dict[str, Plot], out: Path) -> str:
    """The report page: numbers as tables, plots embedded by path relative to the page."""
    def img(key: str, alt: str) -> list[str]:
        return [f"![{alt}]({os.path.relpath(plots[key].path, out)})", ""] if key in plots else []

    prov, runs = numbers["provenance"], numbers["runs"]
    lines = [f"# {title}", "", f"Written by landing {prov['landing_version']} (git {prov['git'] or 'unknown'}) on "
             f"{prov['machine']}, Python {prov['python']}.", "", "## Runs", ""]
    lines += _md_table(["run", "case", "curriculum", "simulator", "selected seed", "trained with"],
                       [[r["label"], r["case"], r["curriculum"], r["simulator"], r["selected_seed"],
                         f"landing {r['provenance']['landing_version']} git {r['provenance']['git']}"] for r in runs])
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
    lines += ["## Hyper-parameters", "", "theta_max = atan(k_a a_mp,max / g) and f_ag = 4 n_theta k_man "
              "omega_mp / (2 pi); the points are the cases of these runs.", ""]
    lines += img("theta_max", "theta_max over a_mp,max") + img("f_ag", "f_ag over omega_mp")
    lines += ["## State-action visits", "", "Per curriculum step: pairs (state x action), unvisited pairs and "
              "the most visited states with the action tried most there. In the sequential curriculum a new "
              "step's counts start as a copy of the previous step's (METHOD.md A9).", ""]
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
            "episodes_per_step": {str(s): v for s, v in r.completed_steps.items()},
            "visits": {str(s): visit_stats(r, s) for s in sorted(r.episodes)},
            "provenance": {k: source.get(k) for k in ("landing_version", "git", "machine")}}


def build_report(registry: Any, run_dirs: list[str | os.PathLike[str]],
                 out: str | os.PathLike[str] | None = None, *, trials: int = 3, scenario: str | None = None,
                 title: str | None = None) -> Report:
    """Write every plot, ``report.md`` and ``report.json`` for the runs; ``out`` defaults to the
    run folder (one run). ``trials`` landings per run are re-run for the trajectory plot (0: none)."""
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
            r.config.case.scenario(scenario)  # raises with the valid names before anything is written
    out = Path(out)  # created only once every run folder has been read
    out.mkdir(parents=True, exist_ok=True)
    plots: dict[str, Plot] = {}
    numbers: dict[str, Any] = {"runs": [], "success": success_table(runs)}
    for r in runs:
        slug = _slug(r.label)
        plots[f"reward:{r.label}"] = plot_rewards(r, out / f"reward_{slug}.png")
        seed = r.selected_seed if r.selected_seed in r.episodes else min(r.episodes)
        plots[f"visits:{r.label}"] = plot_visits(r, seed, out / f"visits_{slug}.png")
        entry = _run_numbers(r)
        if trials:
            rec = record_trajectories(registry, r, trials, scenario)
            plots[f"trajectory:{r.label}"] = plot_trajectories(
                rec, f"{r.label}: seed {rec['seed']}, scenario {rec['scenario']}, noiseless",
                out / f"trajectory_{slug}.png")
            entry["trajectories"] = {"scenario": rec["scenario"], "seed": rec["seed"], "end": rec["end"],
                                     "end_time_s": rec["end_time_s"].tolist()}
        numbers["runs"].append(entry)
    scenarios = list(dict.fromkeys(s.name for r in runs for s in r.config.case.scenarios))
    plots["success"] = plot_success(numbers["success"], scenarios, out / "success.png")
    cases = list({r.config.case.name: r.config.case for r in runs}.values())
    plots["theta_max"] = plot_theta_max(cases, out / "theta_max.png")
    plots["f_ag"] = plot_agent_frequency(cases, out / "agent_frequency.png")
    from .run import provenance

    numbers.update(provenance=provenance(), scenarios=scenarios)
    md = out / "report.md"
    atomic_write_text(md, markdown(title or f"Report: {', '.join(r.label for r in runs)}", numbers, plots, out))
    write_json(out / "report.json", numbers)
    return Report(out=out, markdown=md, plots=plots, numbers=numbers)
