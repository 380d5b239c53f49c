"""Training methods: the paper's stays exactly today's; fine-tuning, gating, ensembles, seed banks."""

from __future__ import annotations

import json

import numpy as np
import pytest

import landing.runs as runlib
from landing.errors import ConfigError
from landing.evaluation.seeds import SeedBank
from landing.learning.methods import Method
from landing.runs.config import load_run_config

TINY = {"success_needed": 3, "success_window": 5, "max_episodes_per_step": 40, "eps_hold_episodes": 5,
        "eps_end_episode": 20, "envs_per_seed": 2}
# Recorded with main at 4f08110 (before methods existed): seeds 0-3 of the tiny budget above.
PAPER_EPISODES_PER_STEP = [[12, 26, 17, 40, 12], [9, 11, 6, 40, 40], [11, 23, 35, 40, 11], [5, 12, 40, 40, 40]]


def _cfg(registry, seeds=4, **train):
    return load_run_config(registry, {}, {}, {"seeds": seeds, "validation_trials": 3,
                                              "train": {**TINY, **train}, "eval": {"trials": 3, "batch": 3}})


def test_paper_method_reproduces_todays_training(registry, tmp_path):
    cfg = _cfg(registry, method="paper")
    assert cfg.train.method is Method.PAPER
    summary = runlib.run(registry, cfg, tmp_path)
    assert [s["episodes_per_step"] for s in summary["train"]["seeds"]] == PAPER_EPISODES_PER_STEP
    assert [s["validation_success"] for s in summary["train"]["seeds"]] == [0.0] * 4  # tiny budget: none lands
    assert summary["selected_seed"] == 0 and summary["train"]["method"] == "paper"
    assert not (tmp_path / "finetune.json").exists()


def test_finetune_method_changes_the_tables_after_the_same_curriculum(registry, tmp_path):
    paper = runlib.train(registry, _cfg(registry, seeds=2, method="paper"), tmp_path / "paper")
    cfg = _cfg(registry, seeds=2, method="finetune",
               method_options={"episodes": 3, "gate_trials": 2, "gate_rounds": 1, "gate_success": 1.0})
    tuned = runlib.train(registry, cfg, tmp_path / "ft")
    for p, t in zip(paper["seeds"], tuned["seeds"]):
        assert p["episodes_per_step"] == t["episodes_per_step"]  # the curriculum is the paper's
        # gate_success 1.0 cannot be met by a tiny agent: the budget (1 + gate_rounds rounds) is used up
        assert t["finetune_rounds"] == 2 and len(t["gate"]) == 2 and t["gate_passed"] is False
        assert t["finetune_episodes"] >= 2 * 3
        a = np.load(tmp_path / "paper" / f"seed_{p['seed']}.npz")
        b = np.load(tmp_path / "ft" / f"seed_{p['seed']}.npz")
        assert b["visits"].sum() > a["visits"].sum()  # fine-tuning transitions updated the tables
    record = json.loads((tmp_path / "ft" / "finetune.json").read_text())
    assert record["method"] == "finetune" and record["config"]["episodes"] == 3
    # a resumed run whose fine-tuning finished does not fine-tune twice
    before = np.load(tmp_path / "ft" / "seed_0.npz")["visits"].sum()
    again = runlib.train(registry, cfg, tmp_path / "ft", resume=True)
    assert [s["finetune_episodes"] for s in again["seeds"]] == [s["finetune_episodes"] for s in tuned["seeds"]]
    assert np.load(tmp_path / "ft" / "seed_0.npz")["visits"].sum() == before


def test_bad_method_settings_are_one_line_errors(registry):
    with pytest.raises(ConfigError, match="train.method = 'bogus' is invalid"):
        _cfg(registry, method="bogus")
    with pytest.raises(ConfigError, match="unknown key 'train.method_options.episode'"):
        _cfg(registry, method_options={"episode": 3})
    with pytest.raises(ConfigError, match="gate_success"):
        _cfg(registry, method_options={"gate_success": 1.5})


class _Fixed:
    def __init__(self, action):
        self.action = action

    def greedy(self, states):
        return np.full(len(states), self.action)


def test_seed_bank_gives_each_block_of_environments_its_own_agent():
    bank = SeedBank([_Fixed(0), _Fixed(2), _Fixed(1)], trials_each=4)
    assert bank.greedy(np.zeros((12, 5), dtype=int)).tolist() == [0] * 4 + [2] * 4 + [1] * 4


def test_dq_ensemble_is_greedy_on_the_mean_q(registry):
    from landing.plugins.agent_dq import DoubleQAgent, DQConfig

    rng = np.random.default_rng(0)
    agents = []
    for _ in range(3):
        a = DoubleQAgent(DQConfig(), (2, 3, 3, 3, 7), 3, np.ones(1))
        a.q_a, a.q_b = rng.normal(size=a.q_a.shape), rng.normal(size=a.q_a.shape)
        a.visits[:] = 1
        agents.append(a)
    ens = DoubleQAgent.ensemble(agents)
    states = np.stack([rng.integers(0, m, 50) for m in (2, 3, 3, 3, 7)], axis=1)
    mean_q = np.mean([a.q_mean(states) for a in agents], axis=0)
    assert (ens.greedy(states) == mean_q.argmax(axis=1)).all()
    assert ens.visits.sum() == 3 * agents[0].visits.sum()
    other = DoubleQAgent(DQConfig(), (2, 3, 3, 3, 5), 3, np.ones(1))
    with pytest.raises(ConfigError, match="table shape"):
        DoubleQAgent.ensemble([agents[0], other])


def test_dq_vote_ensemble_takes_the_majoritys_action_whatever_the_scale_of_one_members_values():
    from landing.plugins.agent_dq import DoubleQAgent, DQConfig

    def agent(q_row):
        a = DoubleQAgent(DQConfig(), (1, 1, 1, 1, 2), 3, np.ones(1))
        a.q_a[...] = a.q_b[...] = np.array(q_row)
        return a

    # two members prefer action 0 by a little, one prefers action 2 by a lot
    members = [agent([1.0, 0.9, 0.0]), agent([0.5, 0.4, 0.0]), agent([0.0, 0.0, 100.0])]
    states = np.zeros((1, 5), dtype=np.int64)
    assert DoubleQAgent.ensemble(members).greedy(states)[0] == 2  # the mean follows the loudest member
    vote = DoubleQAgent.ensemble(members, rule="vote")
    assert vote.greedy(states)[0] == 0 and vote.meta["ensemble_rule"] == "vote"
    # a tie (one vote each for 0 and 1) goes to the best mean of the members' values scaled per
    # member: action 1 (0.9 + 1.0) over action 0 (1.0 + 0.0); action 2, with no vote, never
    tie = DoubleQAgent.ensemble([agent([1.0, 0.9, 0.95]), agent([0.0, 500.0, 400.0])], rule="vote")
    assert tie.greedy(states)[0] == 1
    with pytest.raises(ConfigError, match="'mean' or 'vote'"):
        DoubleQAgent.ensemble(members, rule="median")


def test_ensemble_method_evaluates_the_validated_seeds_mean_q(registry, tmp_path):
    cfg = _cfg(registry, seeds=2, method="ensemble", method_options={"member_min_validation": 0.0})
    summary = runlib.run(registry, cfg, tmp_path)
    assert summary["selected_seed"] == "ensemble" and summary["ensemble_of"] == [0, 1]
    _, _, agent, label = runlib.load_agent(registry, tmp_path)  # what `landing eval RUN_DIR` flies
    assert label == "ensemble"
    members = [np.load(tmp_path / f"seed_{s}.npz") for s in (0, 1)]
    assert np.allclose(agent.q_a, (members[0]["q_a"] + members[1]["q_a"]) / 2)
    ev = json.loads((tmp_path / "evaluation.json").read_text())
    assert ev["seed"] == "ensemble" and ev["ensemble_of"] == [0, 1]
    # every-seed statistics: min <= mean <= max of the seeds' validation rates, per cell
    val = json.loads((tmp_path / "validation.json").read_text())["seeds"]
    st = summary["over_seeds"]
    cell = st["validation"]["rpm1.6"]["noisy"]
    rates = [v["success_rate"]["rpm1.6"]["noisy"] for v in val.values()]
    assert (cell["min"], cell["max"]) == (min(rates), max(rates)) and cell["min"] <= cell["mean"] <= cell["max"]
    assert set(st["evaluation"]) == set(ev["success_rate"]) and st["evaluation_trials_per_seed"] == 3


def test_ensemble_members_keep_the_best_seed_when_none_passes():
    from landing.evaluation.seeds import ensemble_members

    val = {"selected_seed": 7, "seeds": {"5": {"mean": 0.5}, "6": {"mean": 0.95}, "7": {"mean": 0.97}}}
    assert ensemble_members(val, 0.9) == [6, 7]
    assert ensemble_members(val, 0.99) == [7]


def test_landing_run_defaults_to_the_robust_method_and_its_settings_yield_to_the_file_and_the_cli():
    from landing.learning.methods import run_defaults
    from landing.registry import build_registry

    assert run_defaults({}, {}) == {"method": "robust"}
    assert run_defaults({}, {"method": "paper"}) == {"method": "paper"}
    assert run_defaults({"train": {"method": "ensemble"}}, {}) == {}  # the file's method stays
    reg = build_registry()
    robust = load_run_config(reg, {}, {}, {"train": {"method": "robust"}})
    assert robust.train.envs_per_seed == 16 and robust.case.extra_curriculum_steps == 1 and robust.seeds == 4
    assert robust.train.randomize.observer and robust.train.randomize.wind and robust.train.randomize.body
    assert robust.train.later_steps_epsilon == 0.1 and robust.train.max_episodes_per_step == 6000
    # the paper's method is untouched by any of it
    paper = load_run_config(reg, {}, {}, {"train": {"method": "paper"}})
    assert paper.train.envs_per_seed == 1 and paper.case.extra_curriculum_steps == 0
    assert paper.train.later_steps_epsilon == 0.0  # METHOD.md A10
    assert not (paper.train.randomize.observer or paper.train.randomize.wind or paper.train.randomize.body)
    # what the file or the CLI chose stays: a randomize table replaces the method's whole
    mine = load_run_config(reg, {"train": {"method": "robust", "randomize": {"wind": {"speed_m_s": {"uniform": [0, 1]}}}},
                                 "case_overrides": {"extra_curriculum_steps": 0}}, {}, {"train": {"envs_per_seed": 2}})
    assert mine.train.envs_per_seed == 2 and mine.case.extra_curriculum_steps == 0
    assert not mine.train.randomize.observer and mine.train.randomize.wind == {"speed_m_s": {"uniform": [0, 1]}}
    # a simulator without per-environment mass properties trains without the mass draws
    jsb = load_run_config(reg, {}, {"sim": "jsbsim"}, {"train": {"method": "robust"}})
    assert not jsb.train.randomize.body and jsb.train.randomize.wind


def test_the_robust_wind_takes_the_same_share_of_every_cases_attitude_authority():
    """2 m/s of wind takes 10.6 % of the simulation case's g tan(theta_max) and would take 43 %
    of the hardware case's (5.6 deg): the method's draw is scaled to the case and the body, and
    a wind the run file gives is the file's."""
    from landing.learning.methods import lateral_authority_share
    from landing.registry import build_registry

    reg = build_registry()
    sim = load_run_config(reg, {}, {}, {"train": {"method": "robust"}})
    hw = load_run_config(reg, {}, {}, {"case": "hardware-rpm0.4", "train": {"method": "robust"}})
    light = load_run_config(reg, {"vehicle": {"body": {"preset": "crazyflie2"}}}, {}, {"train": {"method": "robust"}})
    bounds = {name: cfg.train.randomize.wind["speed_m_s"]["uniform"][1] for name, cfg in
              (("sim", sim), ("hw", hw), ("light", light))}
    assert bounds["sim"] == 2.0 and bounds["hw"] == pytest.approx(0.5)
    for cfg in (sim, hw, light):
        share = lateral_authority_share(cfg.case, cfg.body, cfg.train.randomize.wind["speed_m_s"]["uniform"][1])
        assert share == pytest.approx(0.1063, abs=5e-4)
    assert lateral_authority_share(hw.case, hw.body, 2.0) == pytest.approx(0.425, abs=1e-3)
    mine = load_run_config(reg, {"train": {"randomize": {"wind": {"speed_m_s": {"uniform": [0, 3]}}}}},
                           {}, {"case": "hardware-rpm0.4", "train": {"method": "robust"}})
    assert mine.train.randomize.wind["speed_m_s"] == {"uniform": [0, 3]}


def test_the_finer_final_step_appends_curriculum_steps_and_the_paper_case_is_unchanged():
    from landing.case import get_case

    paper = get_case("simulation-rpm1.6")
    finer = paper.replace(extra_curriculum_steps=1)
    assert paper.n_cs == 4 and finer.n_cs == 5
    assert finer.p_lim[:5].tolist() == paper.p_lim.tolist() and finer.p_lim[5] == pytest.approx(0.8 ** 10)
    assert finer.goals(5)["p"][5] * finer.p_max_m == pytest.approx(0.8 ** 10 * 4.5 / 3)  # 0.161 m
    with pytest.raises(ConfigError, match="extra_curriculum_steps"):
        paper.replace(extra_curriculum_steps=-1)


def test_robust_method_trains_a_finer_curriculum_with_randomized_episodes_and_flies_the_ensemble(registry, tmp_path):
    from landing.tables import load_toml

    cfg = load_run_config(registry, {}, {}, {"seeds": 2, "validation_trials": 2, "train": {
        **TINY, "method": "robust", "method_options": {"member_min_validation": 0.0}},
        "eval": {"trials": 2, "batch": 2, "noise": "none"}})
    summary = runlib.run(registry, cfg, tmp_path)
    assert summary["selected_seed"] == "ensemble" and summary["ensemble_of"] == [0, 1]
    assert all(len(s["episodes_per_step"]) == 6 for s in summary["train"]["seeds"])  # the paper's five + one
    _, _, agent, _ = runlib.load_agent(registry, tmp_path)
    assert agent.q_a.shape[0] == 6
    header = (tmp_path / "episodes.csv").read_text().splitlines()[0].split(",")
    assert {"rand.observer.delay_samples", "rand.wind.speed_m_s", "rand.body.mass_kg"} <= set(header)
    # the run folder's config is the whole method: resuming or re-reading it changes nothing
    saved = load_toml(tmp_path / "config.toml")
    assert saved["train"]["method"] == "robust" and saved["case_overrides"]["extra_curriculum_steps"] == 1
    again = load_run_config(registry, saved, {}, {})
    assert again.train == cfg.train and again.case == cfg.case


def test_a_method_default_overridden_by_the_file_survives_the_run_folders_config(registry):
    """[case_overrides] extra_curriculum_steps = 0 equals the preset, but under the robust
    method it differs from the method's default: the resolved config must say it, or reloading
    the run folder (resume) would train another curriculum. (Found by the config fuzz test.)"""
    cfg = load_run_config(registry, {"case_overrides": {"extra_curriculum_steps": 0}}, {},
                          {"train": {"method": "robust"}})
    saved = cfg.to_toml_dict()
    assert saved["case_overrides"]["extra_curriculum_steps"] == 0
    again = load_run_config(registry, saved, {}, {})
    assert again.case == cfg.case and again.train == cfg.train


def _val(noiseless: float, noisy: float = 1.0) -> dict:
    rates = {s: {"noiseless": noiseless, "noisy": noisy} for s in ("static", "rpm1.6")}
    return {"success_rate": rates, "mean": (noiseless + noisy) / 2}


def test_replacement_gate_keeps_the_first_k_seeds_that_pass_and_trains_within_its_budget(registry, tmp_path):
    from landing.runs.selection import replace_failing

    cfg = _cfg(registry, seeds=4, method="robust",
               method_options={"replace_below": 0.96, "replace_rounds": 2, "replace_oversample": 2.0})
    val = {"seeds": {"0": _val(1.0), "1": _val(0.9), "2": _val(0.97, 0.5), "3": _val(0.95)}, "selected_seed": 0}
    later = {4: _val(1.0), 5: _val(0.5), 6: _val(0.99), 7: _val(1.0)}
    rounds = []
    out = replace_failing(cfg, tmp_path, val, lambda c, folder: rounds.append((c.seed, c.seeds, folder.name)),
                          lambda seeds: {str(s): later[s] for s in seeds})
    assert rounds == [(4, 4, "replace1")]  # 2 missing x oversample 2, numbered on from the run's seeds
    assert list(out["seeds"]) == ["0", "2", "4", "6"]  # the first four that pass, in seed order
    assert sorted(out["left_out"]) == ["1", "3", "5", "7"]  # 7 passed too, beyond the four
    assert out["selected_seed"] == 0 and out["replacement"]["trained"] == 8
    assert out["replacement"]["kept_below_gate"] == []
    # a noisy cell below the gate does not count (the gate is on the noiseless cells)
    assert "2" in out["seeds"]


def test_replacement_gate_out_of_budget_fills_with_the_best_rejected_and_says_so(registry, tmp_path):
    from landing.runs.selection import replace_failing

    cfg = _cfg(registry, seeds=2, method="robust",
               method_options={"replace_below": 0.96, "replace_rounds": 1, "replace_oversample": 1.0})
    val = {"seeds": {"0": _val(0.5), "1": _val(0.9)}, "selected_seed": 1}
    out = replace_failing(cfg, tmp_path, val, lambda c, folder: None, lambda seeds: {str(s): _val(0.8) for s in seeds})
    assert list(out["seeds"]) == ["1", "2"] and out["replacement"]["kept_below_gate"] == [1, 2]
    assert out["selected_seed"] == 1


def test_a_run_with_the_replacement_gate_trains_new_seeds_and_records_every_one(registry, tmp_path):
    """A tiny budget lands nothing, so every round fails the gate: the budget is spent, each
    round is a training folder of its own, every table is in the run folder, and a resumed run
    changes nothing."""
    cfg = _cfg(registry, seeds=2, method="ensemble",
               method_options={"replace_below": 0.5, "replace_rounds": 2, "replace_oversample": 1.5})
    summary = runlib.run(registry, cfg, tmp_path / "r")
    rep = summary["train"]["replacement"]
    assert [r["seeds"] for r in rep["rounds"]] == [[2, 3, 4], [5, 6, 7]] and rep["trained"] == 8
    assert [t["folder"] for t in rep["training"]] == ["replace1", "replace2"]
    assert rep["seeds"] == [0, 1] and rep["kept_below_gate"] == [0, 1]
    for s in range(8):
        assert (tmp_path / "r" / f"seed_{s}.npz").exists()
    val = json.loads((tmp_path / "r" / "validation.json").read_text())
    assert sorted(val["left_out"], key=int) == [str(s) for s in range(2, 8)]
    assert summary["over_seeds"]["seeds"] == [0, 1]
    # killed after the first replacement round: resuming trains only what is missing, to the same numbers
    import shutil

    shutil.copytree(tmp_path / "r", tmp_path / "k")
    for name in ("summary.json", "evaluation.json"):
        (tmp_path / "k" / name).unlink()
    shutil.rmtree(tmp_path / "k" / "replace2")
    again = runlib.run(registry, cfg, tmp_path / "k", resume=True)
    assert again["train"]["replacement"]["rounds"] == rep["rounds"]
    assert again["eval"] == summary["eval"] and again["over_seeds"] == summary["over_seeds"]
