"""The report's figures: each drawn on a bare Agg figure, saved as a PNG and read back.

Every plotting function returns a :class:`Plot` whose ``data`` is read back from the drawn
matplotlib artists, so what a test checks is what the PNG shows. matplotlib is imported only
inside :func:`_figure`: importing this module (or :mod:`landing.runs.report`) stays light.
Reading run folders and the numbers live in :mod:`landing.runs.rundata`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..case import TrainingCase, agent_frequency_hz, theta_max_rad
from .rundata import CELL, RunData

__all__ = ["Plot", "plot_rewards", "plot_success", "plot_trajectories", "plot_trajectories_3d", "plot_theta_max",
           "plot_agent_frequency", "plot_visits"]

K_A_VALUES = (1.0, 2.0, 3.0, 4.0)  # the paper's figure sweeps k_a around its choice of 3
K_MAN_VALUES = (5.0, 10.0, 15.0, 20.0)  # ... and k_man around its choice of 15


@dataclass(frozen=True)
class Plot:
    """One PNG and what it shows: per axes its title, axis labels and the drawn artists by gid."""

    path: Path
    data: list[dict[str, Any]]


# --------------------------------------------------------------------------- figures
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
    """x, y, z of vehicle (solid) and platform (dashed) over time per trial, plus the top view.

    ``rec`` is :func:`landing.runs.rundata.record_trajectories` output: ``time_s`` is (steps, trials), each
    row's episode clock in s (a (steps,) clock shared by every trial is accepted too).
    """
    fig, axes = _figure(2, 2, (10, 6.5))
    traj = rec["trajectory"]
    times = np.asarray(rec["time_s"], float)
    if times.ndim == 1:
        times = np.broadcast_to(times[:, None], traj.shape[:2])
    panels = [(axes[0, 0], 0, "x"), (axes[0, 1], 1, "y"), (axes[1, 0], 2, "z")]
    for j in range(traj.shape[1]):
        t = times[:, j]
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


DECK_WINDOW_S = 10.0  # the deck figure: the last seconds before each trial's end


def deck_heaves(rec: dict[str, Any], threshold_m: float = 0.01) -> bool:
    """Did the platform of the recorded trials move vertically (more than ``threshold_m``)?"""
    z = np.asarray(rec["trajectory"], float)[:, :, 5]
    return bool(np.isfinite(z).any() and np.nanmax(z) - np.nanmin(z) > threshold_m)


def plot_deck_heave(rec: dict[str, Any], title: str, path: Path, deck_top_m: float) -> Plot:
    """Deck heave and vehicle height over the last ``DECK_WINDOW_S`` before each recorded trial's
    end (its first contact for a touchdown): the deck's top (platform height + ``deck_top_m``,
    dashed) and the vehicle's centre (solid), world frame, one colour per trial; below, the gap
    between the two. A touchdown timed to a quiescent period meets the deck where its curve is flat."""
    fig, axes = _figure(2, 1, (9, 6.5))
    traj = rec["trajectory"]
    times = np.asarray(rec["time_s"], float)
    if times.ndim == 1:
        times = np.broadcast_to(times[:, None], traj.shape[:2])
    for j in range(traj.shape[1]):
        t = times[:, j] - rec["end_time_s"][j]
        keep = (t <= 1e-9) & (t >= -DECK_WINDOW_S - 1e-9)
        c = f"C{j}"
        deck = traj[keep, j, 5] + deck_top_m
        axes[0, 0].plot(t[keep], traj[keep, j, 2], color=c, gid="vehicle",
                        label=f"trial {j + 1}: {rec['end'][j]} at {rec['end_time_s'][j]:.1f} s")
        axes[0, 0].plot(t[keep], deck, color=c, ls="--", gid="deck")
        axes[1, 0].plot(t[keep], traj[keep, j, 2] - deck, color=c, gid="gap")
    axes[0, 0].set_title("height (solid: vehicle centre, dashed: deck top)")
    axes[0, 0].set_ylabel("height (world) [m]")
    axes[0, 0].legend(fontsize=7)
    axes[1, 0].set_title("vehicle centre over the deck top")
    axes[1, 0].set_ylabel("gap [m]")
    for ax in axes[:, 0]:
        ax.set_xlabel("time to the trial's end [s]")
    fig.suptitle(title)
    return _save(fig, path)


def plot_trajectories_3d(rec: dict[str, Any], title: str, path: Path) -> Plot:
    """The recorded trials in 3-D (world frame, m): vehicle paths solid, platform paths dashed,
    the end of each landing marked (o: on the platform, x: failed)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.5, 6.5))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(projection="3d")
    traj = rec["trajectory"]
    times = np.asarray(rec["time_s"], float)
    if times.ndim == 1:
        times = np.broadcast_to(times[:, None], traj.shape[:2])
    for j in range(traj.shape[1]):
        live = times[:, j] <= rec["end_time_s"][j] + 1e-9
        c = f"C{j}"
        ax.plot(traj[live, j, 0], traj[live, j, 1], traj[live, j, 2], color=c, gid="vehicle",
                label=f"trial {j + 1}: {rec['end'][j]}")
        ax.plot(traj[live, j, 3], traj[live, j, 4], traj[live, j, 5], color=c, ls="--", gid="platform")
        if live.any():
            e = traj[live, j][-1]
            ax.scatter([e[0]], [e[1]], [e[2]], color=c, marker="o" if rec["success"][j] else "x")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title(title + "\n(solid: vehicle, dashed: platform origin)", fontsize=9)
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
    from .rundata import visits

    visits = visits(run, seed).sum(axis=-1)  # over actions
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
