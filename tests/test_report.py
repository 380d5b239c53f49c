"""``landing report``: every plot shows the run's data (read back from the drawn artists)."""

from __future__ import annotations

import csv
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import landing.runs as runlib
from landing import ArtifactError, ConfigError
from landing.case import agent_frequency_hz, theta_max_rad
from landing.cli.common import Ctx as _Ctx
from landing.cli.report import report_cmd
from landing.registry import build_registry
from landing.runs.config import load_run_config
from landing.runs.plots import K_A_VALUES, K_MAN_VALUES, plot_trajectories
from landing.runs.report import build_report
from landing.runs.rundata import ACTIONS

TINY = {"success_needed": 3, "success_window": 5, "max_episodes_per_step": 10}


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two seeds trained with a tiny budget, validated and evaluated with 2 trials (~15 s)."""
    reg = build_registry()
    cfg = load_run_config(reg, {}, {"sim": "mujoco"}, {"case": "simulation-rpm1.6", "seed": 0, "seeds": 2,
                                                       "validation_trials": 2, "train": TINY,
                                                       "eval": {"trials": 2, "batch": 2}})
    out = tmp_path_factory.mktemp("runs") / "tiny"
    runlib.run(reg, cfg, out)
    return out


def _rows(run: Path) -> list[dict[str, str]]:
    with open(run / "episodes.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def _panel(plot, title_part: str) -> dict:
    matches = [d for d in plot.data if title_part in d["title"]]
    assert len(matches) == 1, [d["title"] for d in plot.data]
    return matches[0]


def test_report_plots_show_the_run(tiny_run: Path, tmp_path: Path) -> None:
    reg = build_registry()
    out = tmp_path / "report"
    rep = build_report(reg, [tiny_run], out, trials=2)
    summary = json.loads((tiny_run / "summary.json").read_text())
    validation = json.loads((tiny_run / "validation.json").read_text())
    rows = _rows(tiny_run)
    case = load_run_config(reg, {}, {}, {"case": "simulation-rpm1.6"}).case
    for name in ("reward_tiny.png", "success.png", "trajectory_tiny.png", "theta_max.png", "agent_frequency.png",
                 "visits_tiny.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name

    # reward per episode: one panel per seed, the whole log, a red line per completed step
    reward = rep.plots["reward:tiny"]
    for s in summary["train"]["seeds"]:
        d = _panel(reward, f"seed {s['seed']} ")
        mine = [r for r in rows if int(r["seed"]) == s["seed"]]
        (x, y), = d["lines"]["return"]
        assert len(y) == len(mine) == s["episodes"]
        np.testing.assert_allclose(y, [float(r["return"]) for r in mine])
        bounds = [bx[0] for bx, _ in d["lines"]["boundary"]]
        assert len(bounds) == len(s["episodes_per_step"]) == case.n_steps
        np.testing.assert_allclose(bounds, np.cumsum(s["episodes_per_step"]) - 0.5)
        assert "[-]" in d["ylabel"] and "episode" in d["xlabel"]

    # success: bars are the mean over the two validated seeds, error bars their std, dots the seeds
    d = _panel(rep.plots["success"], "validation (noiseless")
    scen = [sc.name for sc in case.scenarios]
    rates = np.array([[validation["seeds"][str(k)]["success_rate"][s]["noiseless"] for s in scen] for k in (0, 1)])
    heights = [h for _, h in d["bars"]["mean"]]
    np.testing.assert_allclose(heights, 100 * rates.mean(axis=0))
    np.testing.assert_allclose([e[2] for e in d["errorbars"]["std"]], 100 * rates.std(axis=0))
    assert len(d["lines"]["seed"][0][1]) == rates.size
    assert d["ylabel"] == "success rate [%]"
    ev = _panel(rep.plots["success"], "evaluation (noisy")
    assert [h for _, h in ev["bars"]["mean"]] == pytest.approx(
        [100 * summary["eval"]["success_rate"][s]["noisy"] for s in scen])

    # trajectories: 2 trials, vehicle and platform per axis, each cut at its end time
    traj = rep.plots["trajectory:tiny"]
    ends = rep.numbers["runs"][0]["trajectories"]["end_time_s"]
    for axis in "xyz":
        d = _panel(traj, f"{axis} position")
        assert len(d["lines"]["vehicle"]) == len(d["lines"]["platform"]) == 2
        assert d["xlabel"] == "time since reset [s]" and d["ylabel"].endswith("[m]")
        for (t, _), end in zip(d["lines"]["vehicle"], ends):
            assert t[-1] <= end + 1e-9 and end - t[-1] < 2 / case.f_ag_hz
            assert t[-1] == pytest.approx(end)  # the recorded episode clock: the last point is the end
    z_vehicle = _panel(traj, "z position")["lines"]["vehicle"][0][1]
    assert z_vehicle[0] == pytest.approx(case.z_init_eval_m, abs=0.1)
    x_platform = _panel(traj, "x position")["lines"]["platform"][0][1]
    assert np.ptp(x_platform) > 0.1  # the rpm platform moves

    # the paper's hyper-parameter figures: one curve per k_a / k_man, on the case functions
    d = rep.plots["theta_max"].data[0]
    assert len(d["lines"]["k_a"]) == len(set(K_A_VALUES) | {case.k_a})
    for (a, th), k in zip(d["lines"]["k_a"], sorted(set(K_A_VALUES) | {case.k_a})):
        np.testing.assert_allclose(th, np.degrees(theta_max_rad(a, k)))
    (cx, cy), = d["lines"]["case"]
    assert (cx[0], cy[0]) == pytest.approx((case.a_mp_max_m_s2, np.degrees(case.theta_max_rad)))
    assert d["ylabel"] == "theta_max [deg]" and "[m/s^2]" in d["xlabel"]
    d = rep.plots["f_ag"].data[0]
    assert len(d["lines"]["k_man"]) == len(set(K_MAN_VALUES) | {case.k_man})
    for (w, f), k in zip(d["lines"]["k_man"], sorted(set(K_MAN_VALUES) | {case.k_man})):
        np.testing.assert_allclose(f, agent_frequency_hz(w, case.n_theta, k))
    assert d["ylabel"] == "f_ag [Hz]" and "[rad/s]" in d["xlabel"]

    # visits: a heat map per curriculum step of the selected seed, the table counts every seed's pairs
    selected = summary["selected_seed"]
    visits = np.load(tiny_run / f"seed_{selected}.npz")["visits"]
    vis = rep.plots["visits:tiny"].data
    assert len(vis) == case.n_steps
    for k, d in enumerate(vis):
        np.testing.assert_allclose(d["images"][0], np.log10(1 + visits[k].sum(-1).reshape(27, -1)))
    stats = rep.numbers["runs"][0]["visits"][str(selected)]
    assert [s["unvisited"] for s in stats] == [int((visits[k] == 0).sum()) for k in range(case.n_steps)]
    top = stats[0]["top_states"][0]
    busiest = np.unravel_index(visits[0].sum(-1).argmax(), visits[0].shape[:-1])
    assert top["visits"] == int(visits[0].sum(-1).max())
    assert top["action"] == ACTIONS[int(visits[0][busiest].argmax())]

    # the page embeds every plot and lists the numbers
    md = (out / "report.md").read_text()
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    assert sorted(images) == sorted(p.path.name for p in rep.plots.values())
    for s in summary["train"]["seeds"]:
        assert f"| tiny | {s['seed']} | {', '.join(map(str, s['episodes_per_step']))} | {s['episodes']} |" in md
    assert "| group | source | noise | n | " + " | ".join(scen) + " |" in md
    assert f"git {runlib.provenance()['git']}" in md
    assert json.loads((out / "report.json").read_text())["runs"][0]["selected_seed"] == selected


def test_report_of_a_killed_training(tiny_run: Path, tmp_path: Path) -> None:
    """A run killed inside step 2: boundaries only for the two completed steps, no success data yet."""
    run = tmp_path / "killed"
    shutil.copytree(tiny_run, run)
    for name in ("summary.json", "validation.json", "evaluation.json"):
        (run / name).unlink()
    progress = json.loads((run / "progress.json").read_text())
    keep = []
    for p in progress["progress"]:
        p["episodes_per_step"] = p["episodes_per_step"][:2]
        keep.append((p["seed"], sum(p["episodes_per_step"]) + 1))  # + 1 episode of step 2
    (run / "progress.json").write_text(json.dumps(progress))
    rows = _rows(run)
    kept = [r for r in rows if int(r["episode"]) < dict(keep)[int(r["seed"])]]
    with open(run / "episodes.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(kept)
    rep = build_report(build_registry(), [run], trials=0)
    assert rep.out == run and (run / "report.md").exists() and "trajectory:killed" not in rep.plots
    for seed, n in keep:
        d = _panel(rep.plots["reward:killed"], f"seed {seed} ")
        assert len(d["lines"]["boundary"]) == 2
        assert len(d["lines"]["return"][0][1]) == n
        assert "2 of 5 curriculum steps completed" in d["title"]
    assert rep.numbers["success"] == []


def test_success_mean_and_std_over_runs(tiny_run: Path, tmp_path: Path) -> None:
    """Two runs of one group (seeds 0 and 1): mean and std of their final evaluations."""
    runs = []
    for k, rate in ((0, 0.5), (1, 1.0)):
        run = tmp_path / f"seed{k}"
        shutil.copytree(tiny_run, run)
        ev = json.loads((run / "evaluation.json").read_text())
        ev["seed"] = k
        ev["success_rate"]["static"]["noiseless"] = rate
        (run / "evaluation.json").write_text(json.dumps(ev))
        val = json.loads((run / "validation.json").read_text())
        for seed, v in (("0", 0.2), ("1", 0.6)):
            val["seeds"][seed]["success_rate"]["eight"]["noiseless"] = v + 0.2 * k
        (run / "validation.json").write_text(json.dumps(val))
        runs.append(run)
    with pytest.raises(ConfigError, match="--out"):
        build_report(build_registry(), runs, trials=0)
    rep = build_report(build_registry(), runs, tmp_path / "both", trials=0)
    row = next(r for r in rep.numbers["success"]
               if (r["source"], r["noise"], r["scenario"]) == ("evaluation", "noiseless", "static"))
    assert row["n_seeds"] == 2 and row["seeds"] == [0, 1]
    assert (row["mean"], row["std"]) == pytest.approx((0.75, 0.25))
    d = _panel(rep.plots["success"], "evaluation (noiseless")
    assert d["bars"]["mean"][0][1] == pytest.approx(75.0)
    assert d["errorbars"]["std"][0][2] == pytest.approx(25.0)
    assert "| 75 +- 25 |" in (tmp_path / "both" / "report.md").read_text()
    # validation: both seeds of both runs (0.2, 0.6, 0.4, 0.8) on the last scenario
    row = next(r for r in rep.numbers["success"]
               if (r["source"], r["noise"], r["scenario"]) == ("validation", "noiseless", "eight"))
    assert row["n_seeds"] == 4 and (row["mean"], row["std"]) == pytest.approx((0.5, np.std([0.2, 0.6, 0.4, 0.8])))
    d = _panel(rep.plots["success"], "validation (noiseless")
    assert d["errorbars"]["std"][-1][1:] == pytest.approx((50.0, 100 * np.std([0.2, 0.6, 0.4, 0.8])))


def test_report_command(tiny_run: Path, tmp_path: Path) -> None:
    obj = _Ctx()
    obj._registry = build_registry()
    res = CliRunner().invoke(report_cmd, [str(tiny_run), "--out", str(tmp_path / "r"), "--trials", "0"], obj=obj)
    assert res.exit_code == 0, res.output
    assert f"report page: {tmp_path / 'r' / 'report.md'}" in res.output
    res = CliRunner().invoke(report_cmd, [str(tmp_path / "missing")], obj=obj)
    assert isinstance(res.exception, ArtifactError) and "not found" in str(res.exception)


def test_trajectory_plot_time_axis(tmp_path: Path) -> None:
    """Each trial is drawn on its own clock (steps, trials); a shared (steps,) clock still works."""
    t = np.array([[0.1, 0.2], [0.2, 0.4], [0.3, 0.6], [0.4, 0.8]])
    traj = np.arange(4 * 2 * 6, dtype=float).reshape(4, 2, 6)
    rec = {"time_s": t, "trajectory": traj, "end_time_s": np.array([0.3, 0.8]),
           "end": ["touchdown", "timeout"], "success": np.array([True, False])}
    d = _panel(plot_trajectories(rec, "two clocks", tmp_path / "a.png"), "x position")
    (t0, x0), (t1, x1) = d["lines"]["vehicle"]
    np.testing.assert_allclose(t0, [0.1, 0.2, 0.3])  # cut at its end time
    np.testing.assert_allclose(x0, traj[:3, 0, 0])
    np.testing.assert_allclose(t1, t[:, 1])
    np.testing.assert_allclose(d["lines"]["platform"][1][1], traj[:, 1, 3])
    shared = _panel(plot_trajectories({**rec, "time_s": t[:, 0]}, "one clock", tmp_path / "b.png"),
                    "x position")
    np.testing.assert_allclose(shared["lines"]["vehicle"][1][0], t[:, 0])


def test_report_imports_no_matplotlib() -> None:
    code = "import sys, landing.report, landing.plots; print('matplotlib' in sys.modules)"
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.strip() == "False"


def test_report_draws_the_trajectories_in_3d(tiny_run: Path, tmp_path: Path) -> None:
    rep = build_report(build_registry(), [tiny_run], tmp_path / "r3", trials=2)
    plot = rep.plots["trajectory3d:tiny"]
    assert plot.path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    (d,) = plot.data
    assert len(d["lines"]["vehicle"]) == len(d["lines"]["platform"]) == 2  # one path each per trial
    assert "(solid: vehicle, dashed: platform origin)" in d["title"]


def test_report_on_a_heaving_deck_draws_deck_heave_and_vehicle_height(tiny_run: Path, tmp_path: Path) -> None:
    """`landing report RUN --scenario stewart`: the last 10 s of deck top and vehicle centre per
    trial, and their gap (what an operator reads the quiescent-period timing from); a level
    deck's report has no such figure."""
    rep = build_report(build_registry(), [tiny_run], tmp_path / "deck", trials=2, scenario="stewart")
    plot = rep.plots["deck:tiny"]
    assert plot.path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    heights, gaps = plot.data
    assert len(heights["lines"]["vehicle"]) == len(heights["lines"]["deck"]) == 2 and len(gaps["lines"]["gap"]) == 2
    for (t, z_deck), (_, z_vehicle), (_, gap) in zip(heights["lines"]["deck"], heights["lines"]["vehicle"],
                                                      gaps["lines"]["gap"]):
        assert -10.0 - 1e-6 <= t.min() and t.max() <= 1e-6 and np.ptp(z_deck) > 0.01  # the deck heaved
        np.testing.assert_allclose(z_vehicle - z_deck, gap)
    assert "deck heave and vehicle height" in rep.markdown.read_text()
    level = build_report(build_registry(), [tiny_run], tmp_path / "level", trials=1)
    assert "deck:tiny" not in level.plots


def test_replay_writes_a_gif_of_the_trial(tiny_run: Path, tmp_path: Path) -> None:
    """A few frames (CI): the MuJoCo scene with vehicle and platform, the overlay, the trial's outcome."""
    from PIL import Image

    from landing import MissingDependencyError
    from landing.runs.replay import replay
    from landing.runs.rundata import load_run, record_trajectories

    reg = build_registry()
    res = replay(reg, tiny_run, tmp_path / "landing.gif", "rpm1.6", trial=2, max_frames=4, every=5)
    rec = record_trajectories(reg, load_run(reg, tiny_run, "tiny"), 2, "rpm1.6")
    assert res["frames"] == 4 and res["end"] == rec["end"][1] and res["fps"] == pytest.approx(22.92 / 5)
    im = Image.open(tmp_path / "landing.gif")
    assert im.n_frames == 4 and im.size == (480, 360)
    frames = []
    for k in range(4):
        im.seek(k)
        frames.append(np.asarray(im.convert("RGB")).astype(int))
    for f in frames:
        r, g, b = f[..., 0], f[..., 1], f[..., 2]
        assert ((r > g + 60) & (r > b + 60)).sum() > 100  # the platform
        assert ((b > r + 60) & (b > g + 60)).sum() > 3  # the vehicle
        assert (f[8:60, 8:200] > 200).all(axis=-1).sum() > 50  # the overlay text (light on black)
    assert not np.array_equal(frames[0], frames[3])  # it moves
    with pytest.raises(ConfigError, match="must end in .gif or .mp4"):
        replay(reg, tiny_run, tmp_path / "landing.avi")
    try:
        import imageio  # noqa: F401
    except ImportError:
        with pytest.raises(MissingDependencyError, match=r"pip install 'landing\[render\]'"):
            replay(reg, tiny_run, tmp_path / "landing.mp4")


def test_replay_writes_an_mp4_a_player_reads(tiny_run: Path, tmp_path: Path) -> None:
    """The .mp4 (H.264 through imageio's ffmpeg, landing[render]): read back frame by frame, the
    scene at full size, the platform and the overlay visible, the frames moving."""
    imageio = pytest.importorskip("imageio.v2")  # landing[render]; CI installs it (the test extra)
    from landing.runs.replay import replay

    res = replay(build_registry(), tiny_run, tmp_path / "landing.mp4", "rpm1.6", trial=2, max_frames=6, every=5)
    assert res["frames"] == 6
    reader = imageio.get_reader(tmp_path / "landing.mp4")
    assert reader.get_meta_data()["fps"] == pytest.approx(22.92 / 5, rel=0.02)
    assert reader.get_meta_data()["codec"] == "h264"
    frames = [np.asarray(f).astype(int) for f in reader]
    reader.close()
    assert len(frames) == 6 and all(f.shape == (360, 480, 3) for f in frames)
    for f in frames:
        r, g, b = f[..., 0], f[..., 1], f[..., 2]
        assert ((r > g + 60) & (r > b + 60)).sum() > 100  # the platform (lossy colours: loose margins)
        assert (f[8:60, 8:200] > 180).all(axis=-1).sum() > 30  # the overlay text
    assert np.abs(frames[0] - frames[5]).mean() > 1.0  # it moves
