"""Deep RL through the protocol (issue 24): the SB3 VecEnv over the native batch, the ``sb3``
agent (PPO, SAC, TD3, DDPG) trained by ``landing run --agent sb3``, saved without pickle and
reloaded, evaluated like the tables. Budgets are a few hundred environment steps: these test
the plumbing, not learning (docs/RESULTS.md has the measured comparison)."""

from __future__ import annotations

import importlib.util
import json
import pickle
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")  # landing[sb3]; CI installs it (.ci/run)

from landing.errors import MissingDependencyError
from landing.learning.gym_envs import LandingVectorEnv, observation_scale
from landing.plugins.agent_sb3 import SB3Agent, SB3Config, SB3Ensemble
from landing.plugins.agent_sb3.vecenv import LandingSB3VecEnv
from landing.registry import build_registry

TINY = """seeds = 2
validation_trials = 2

[agent.sb3]
algorithm = "ALGO"
total_env_steps = 256
n_envs = 4
n_steps = 32
batch_size = 32
n_epochs = 1
learning_starts = 64
buffer_size = 1000

[train]
method = "METHOD"

[eval]
trials = 2
batch = 2
noise = "none"
"""


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-c", "from landing.cli import main; main()", *args],
                          check=False, capture_output=True, text=True, cwd=cwd, timeout=600)


def test_sb3_vecenv_steps_one_batch_like_the_native_env_with_sb3_autoreset():
    native = LandingVectorEnv(8)
    venv = LandingSB3VecEnv(8)
    assert venv.core.veh.sim.n_envs == 8  # one simulator for all
    o_native, _ = native.reset(seed=4)
    venv.seed(4)
    o_sb3 = venv.reset()
    scale = observation_scale(venv.core.case)
    assert np.allclose(o_sb3, o_native / scale)  # same episodes, scaled observations
    rng = np.random.default_rng(0)
    ended = 0
    for k in range(600):
        a = rng.uniform(-1, 1, (8, 2)).astype(np.float32)
        o_sb3, r, done, infos = venv.step(a)
        if k < 20:
            o_native, *_ = native.step(a)
            assert np.allclose(o_sb3, o_native / scale)
        for i in np.flatnonzero(done):
            info = infos[i]
            ended += 1
            assert info["terminal_observation"].shape == (10,)
            assert info["TimeLimit.truncated"] == (info["outcome"]["end"] == "timeout")
            assert info["is_success"] == (r[i] == 1.0) and info["episode"]["l"] >= 1
            assert not np.array_equal(info["terminal_observation"], o_sb3[i])  # o_sb3[i]: the new episode's
        if ended >= 8:
            break
    assert ended >= 8 and venv.episodes == ended
    native.close()
    venv.close()


@pytest.mark.parametrize("algorithm", ["sac", "td3", "ddpg"])
def test_off_policy_algorithms_learn_a_few_steps_save_and_reload(tmp_path, algorithm):
    from landing.case import get_case
    from landing.learning.gym_envs import _Landing2D

    case = get_case("simulation-rpm1.6")
    cfg = SB3Config(algorithm=algorithm, total_env_steps=200, n_envs=4, learning_starts=64, buffer_size=500,
                    batch_size=32, gradient_steps=2, hidden_units=16)
    agent = SB3Agent(cfg, case, seed=1)
    rec = agent.learn(lambda n, seed, reward: _Landing2D(n, case.name, "mujoco", "rpm", seed, reward=reward), seed=1,
                      curve_path=tmp_path / "curve.csv")
    assert rec["algorithm"] == algorithm and rec["env_steps"] >= 200
    obs = np.random.default_rng(2).normal(0, 1, (5, 10)).astype(np.float32)
    act = agent.continuous_actions(obs)
    assert act.shape == (5, 2) and (np.abs(act) <= 1).all()
    agent.save(tmp_path / "seed_1.npz")
    with np.load(tmp_path / "seed_1.npz", allow_pickle=False) as data:  # plain arrays: no pickle
        assert len(data.files) > 4
    back = SB3Agent.load(tmp_path / "seed_1.npz", expect={"case": case.name, "shape": [1, 2]})
    assert np.array_equal(back.continuous_actions(obs), act)
    # the evaluation's worker processes get it pickled (config and policy arrays)
    assert np.array_equal(pickle.loads(pickle.dumps(back)).continuous_actions(obs), act)
    with pytest.raises(Exception, match="case is 'simulation-rpm1.6' but 'other' was expected"):
        SB3Agent.load(tmp_path / "seed_1.npz", expect={"case": "other"})


def test_landing_run_trains_evaluates_and_reloads_ppo(tmp_path):
    cfg = tmp_path / "ppo.toml"
    cfg.write_text(TINY.replace("ALGO", "ppo").replace("METHOD", "paper"))
    out = tmp_path / "run"
    r = _cli("run", "--agent", "sb3", "--config", str(cfg), "--out", str(out))
    assert r.returncode == 0, r.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    rates = summary["eval"]["success_rate"]
    assert set(rates) == {"static", "rpm0.4", "rpm0.8", "rpm1.2", "rpm1.6", "eight"}  # the protocol's cells
    assert all(0 <= v["noiseless"] <= 1 for v in rates.values())
    assert [s["env_steps"] for s in summary["train"]["seeds"]] == [256, 256]
    assert "clean_rate" in summary["eval"]  # the touchdown outcomes
    curve = (out / "curve_0.csv").read_text().splitlines()
    assert curve[0].startswith("env_steps,wall_s,episode,success")
    meta = json.loads((out / "seed_0.json").read_text())
    assert meta["agent"] == "sb3" and meta["algorithm"] == "ppo"
    # landing eval on the run folder reloads the saved policy and flies it again
    r = _cli("eval", str(out), "--scenarios", "static", "--trials", "2", "--noise", "none")
    assert r.returncode == 0, r.stderr[-2000:]


def test_sac_checkpoint_restores_networks_optimizers_and_replay_buffer_exactly(tmp_path):
    import torch

    from landing.case import get_case
    from landing.learning.gym_envs import _Landing2D
    from landing.plugins.agent_sb3 import _model, _restore_training, _write_training
    from landing.plugins.agent_sb3.vecenv import LandingSB3VecEnv

    case = get_case("simulation-rpm1.6")
    cfg = SB3Config(algorithm="sac", total_env_steps=160, n_envs=4, learning_starts=32, buffer_size=400,
                    batch_size=16, gradient_steps=1, hidden_units=16)

    def venv():
        return LandingSB3VecEnv(4, core=_Landing2D(4, case.name, "mujoco", "rpm", 3, reward="dense"))

    a = _model(cfg, venv(), 3)
    a.learn(total_timesteps=160)
    _write_training(a, tmp_path / "training_3.pt", [(4, 0.1, 1, 0, -1.0, 12, "timeout")], 12.5)
    b = _model(cfg, venv(), 99)  # another seed: everything that matters must come from the file
    rows, wall = _restore_training(b, tmp_path / "training_3.pt")
    assert rows == [(4, 0.1, 1, 0, -1.0, 12, "timeout")] and wall == 12.5
    assert b.num_timesteps == a.num_timesteps == 160 and b._n_updates == a._n_updates > 0
    for name, sd in a.get_parameters().items():  # policy, actor/critic optimizers, entropy optimizer
        other = b.get_parameters()[name]
        flat_a, flat_b = torch.utils._pytree.tree_flatten(sd)[0], torch.utils._pytree.tree_flatten(other)[0]
        assert len(flat_a) == len(flat_b)
        for x, y in zip(flat_a, flat_b):
            assert torch.equal(x, y) if isinstance(x, torch.Tensor) else x == y, name
    assert torch.equal(a.log_ent_coef, b.log_ent_coef)
    n = a.replay_buffer.pos
    assert n == b.replay_buffer.pos == 40 and not b.replay_buffer.full  # 160 steps / 4 envs
    for k in ("observations", "next_observations", "actions", "rewards", "dones"):
        assert np.array_equal(getattr(a.replay_buffer, k)[:n], getattr(b.replay_buffer, k)[:n]), k
    (tmp_path / "bad.pt").write_bytes((tmp_path / "training_3.pt").read_bytes()[:500])
    with pytest.raises(Exception, match="bad.pt: the training checkpoint cannot be resumed .*delete it"):
        _restore_training(_model(cfg, venv(), 1), tmp_path / "bad.pt")


def test_killed_ppo_training_resumes_from_its_checkpoint_to_the_budget(tmp_path):
    """A run killed mid-training (here: an interrupt from the progress callback at 800 env steps)
    goes on with --resume from its last checkpoint (768 steps) to the budget, keeps the learning
    curve before it, and ends like a run of that budget: a saved policy, no checkpoint left."""
    from landing.runs.config import load_run_config
    from landing.runs.train_seeds import train

    reg = build_registry()
    data = {"seeds": 1, "agent": {"sb3": {"algorithm": "ppo", "total_env_steps": 1024, "n_envs": 4, "n_steps": 32,
                                          "batch_size": 32, "n_epochs": 1, "hidden_units": 16,
                                          "checkpoint_every_env_steps": 256}}}
    cfg = load_run_config(reg, data, {"agent": "sb3"}, {})
    out = tmp_path / "run"

    def kill(progress, wall_s):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train(reg, cfg, out, on_progress=kill, after=False)
    assert (out / "training_0.pt").exists() and not (out / "seed_0.npz").exists()
    import torch

    saved = torch.load(out / "training_0.pt", weights_only=True)
    assert saved["num_timesteps"] == 768
    before = [tuple(r) for r in saved["rows"]]
    summary = train(reg, cfg, out, resume=True, after=False)
    seed = summary["seeds"][0]
    assert seed["env_steps"] == 1024 and seed["resumed_from_env_steps"] == 768
    assert not (out / "training_0.pt").exists()
    curve = (out / "curve_0.csv").read_text().splitlines()[1:]
    assert len(curve) > len(before) and all(c.startswith(f"{r[0]},") for c, r in zip(curve, before))
    back = SB3Agent.load(out / "seed_0.npz")
    assert back.continuous_actions(np.zeros((1, 10), np.float32)).shape == (1, 2)


def test_default_method_forms_a_mean_action_ensemble(tmp_path):
    cfg = tmp_path / "td3.toml"
    cfg.write_text(TINY.replace("ALGO", "td3").replace('method = "METHOD"', "").replace("[train]\n", ""))
    out = tmp_path / "run"
    r = _cli("run", "--agent", "sb3", "--config", str(cfg), "--out", str(out))
    assert r.returncode == 0, r.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["selected_seed"] == "ensemble"
    reg = build_registry()
    ens = reg.get("agent", "sb3").factory.load(out / "seed_ensemble.npz")
    assert isinstance(ens, SB3Ensemble) and len(ens.members) == len(summary["ensemble_of"])
    obs = np.random.default_rng(0).normal(0, 1, (3, 10)).astype(np.float32)
    want = np.mean([m.continuous_actions(obs) for m in ens.members], axis=0)
    assert np.allclose(ens.continuous_actions(obs), want)


def test_missing_sb3_is_one_line_naming_the_extra(monkeypatch):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "stable_baselines3" else real(name, *a))
    reg = build_registry()
    with pytest.raises(MissingDependencyError, match=r"pip install 'landing\[sb3\]'"):
        reg.build("agent", "sb3", case=None)


def test_bad_algorithm_is_a_config_error():
    with pytest.raises(Exception, match="algorithm 'a2c' is not one of ppo, sac, td3, ddpg"):
        SB3Config(algorithm="a2c")


def test_deep_agent_deploys_over_the_sim_io_and_over_mavlink_to_the_same_flight(tmp_path):
    """``landing deploy RUN`` of a deep agent: through the ``sim`` I/O and through MAVLink to the
    SITL in lockstep (same start, same platform phase) it flies the same trajectory, the
    set-points coming from the policy."""
    import csv

    from landing.deploy.build import run_deploy
    from landing.deploy.safety import DeployConfig
    from landing.plugins.io_mavlink import MavlinkConfig
    from landing.plugins.io_sim import SimIOConfig
    from landing.runs.config import load_run_config
    from landing.runs.train_seeds import train
    from landing.testing import SitlProcess, free_udp_port

    reg = build_registry()
    data = {"seeds": 1, "agent": {"sb3": {"algorithm": "ppo", "total_env_steps": 256, "n_envs": 4, "n_steps": 32,
                                          "batch_size": 32, "n_epochs": 1, "hidden_units": 16}}}
    run = tmp_path / "run"
    train(reg, load_run_config(reg, data, {"agent": "sb3"}, {}), run, after=False)
    start, seed, cfg = (0.8, -0.6, 2.0), 11, DeployConfig(t_max_s=4.0)
    s_sim = run_deploy(reg, io_name="sim", io_config=SimIOConfig(start_m=start, seed=seed), run_dir=run,
                       out=tmp_path / "sim", config=cfg)
    port, pport = free_udp_port(), free_udp_port()
    sitl = SitlProcess("--listen", f"udpin:127.0.0.1:{port}", "--platform-listen", f"udpin:127.0.0.1:{pport}",
                       "--speed", "3", "--lockstep", "--lockstep-timeout", "30", "--start", ",".join(map(str, start)),
                       "--seed", str(seed))
    try:
        io = MavlinkConfig(lockstep=True, lockstep_timeout_s=30.0, heartbeat_timeout_s=30.0, state_timeout_s=30.0,
                           time_scale=3.0, platform_connect=f"udpout:127.0.0.1:{pport}")
        s_mav = run_deploy(reg, io_name="mavlink", io_config=io, connect=f"udpout:127.0.0.1:{port}", run_dir=run,
                           out=tmp_path / "mav", config=cfg)
    finally:
        sitl.close()
    assert s_sim["controller"] == s_mav["controller"] == "run (seed 0)"
    assert s_mav["failsafe_events"] == [] and s_mav["end"] == s_sim["end"]

    def rows(name):
        with open(tmp_path / name / "flight.csv", newline="") as fh:
            return list(csv.DictReader(fh))

    a, b = rows("sim"), rows("mav")
    t_a, t_b = (np.array([float(r["t_s"]) for r in x]) for x in (a, b))
    p_a, p_b = (np.array([[float(r[f"vehicle_{k}_m"]) for k in "xyz"] for r in x]) for x in (a, b))
    interp = np.stack([np.interp(t_b, t_a, p_a[:, i]) for i in range(3)], axis=1)
    assert np.abs(interp - p_b).max() < 2e-4  # the link's float32 values and the log's 5 decimals
    pitch = np.array([float(r["pitch_sp_rad"]) for r in b])
    assert len(np.unique(np.round(pitch, 4))) > 3  # the policy's continuous set-points, not a constant
    assert np.abs(p_b[-1] - p_b[0]).max() > 0.3  # it flew somewhere
