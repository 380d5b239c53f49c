"""What a run's method does once the curriculum is done, and how it picks its agent.

``paper``: nothing; the best seed on validation is the run's agent. ``finetune``: the 2D
fine-tuning phase with its validation gate (:func:`finetune_and_gate`, :func:`after_curriculum`).
``ensemble`` / ``robust``: the replacement gate (:func:`replace_failing`: seeds that miss a
noiseless validation cell are replaced by newly trained seeds within a stated budget) and the
ensemble of the validated seeds, their mean Q or their majority vote (:func:`final_agent`).
The methods' settings and defaults are :mod:`landing.learning.methods`."""

from __future__ import annotations

import dataclasses
import inspect
from typing import Any, Callable

import numpy as np

from ..case import TrainingCase
from ..evaluation.seeds import ensemble_members, evaluate_seeds, passes_gate
from ..learning.finetune import FineTuner
from ..learning.methods import Method, MethodConfig
from ..vehicle.simulated import SimulatedVehicle

__all__ = ["final_agent"]


def finetune_and_gate(make_vehicle: Callable[[int], SimulatedVehicle], make_simulator: Callable[..., Any],
                      make_motion: Callable[[Any, int], Any], case: TrainingCase, disc: Any, agents: list[Any],
                      seeds: list[int], envs_per_seed: int, config: MethodConfig, eval_config: Any,
                      vehicle_params: Any, validation_seed: int, scenarios: list[Any],
                      bodies: Callable[[Any], tuple[Any, Any]] | None = None) -> list[dict[str, Any]]:
    """The fine-tuning phase, then the validation gate with its budget; per-seed records."""
    vehicle = make_vehicle(len(agents) * envs_per_seed)
    rngs = [np.random.default_rng([s, 5]) for s in seeds]
    tuner = FineTuner(case, vehicle, agents, disc, envs_per_seed, rngs, config.epsilon)
    records = [{"seed": s, "finetune_rounds": 1, "gate": []} for s in seeds]
    todo = np.ones(len(agents), dtype=bool)
    for round_ in range(config.gate_rounds + 1):
        tuner.run(np.where(todo, config.episodes, 0))
        rates = evaluate_seeds(make_simulator, make_motion, case, disc, agents, scenarios, eval_config,
                               vehicle_params, config.gate_trials, validation_seed + round_, bodies, ["noiseless"])
        means = rates.mean(axis=(1, 2))
        for k in np.flatnonzero(todo):
            records[k]["gate"].append(float(means[k]))
        todo &= means < config.gate_success
        if not todo.any() or round_ == config.gate_rounds:
            break
        for k in np.flatnonzero(todo):
            records[k]["finetune_rounds"] += 1
    for k, rec in enumerate(records):
        rec["finetune_episodes"] = int(tuner.episodes[k])
        rec["finetune_success"] = float(tuner.successes[k] / max(tuner.episodes[k], 1))
        rec["gate_passed"] = bool(rec["gate"][-1] >= config.gate_success)
    vehicle.sim.close()
    return records


def after_curriculum(registry: Any, cfg: Any, rd: Any, disc: Any, agents: list[Any], seeds: list[int],
                     hooks: dict[str, Any]) -> dict[int, dict[str, Any]]:
    """What the run's method does once the curriculum is done: nothing for ``paper``; the
    gated fine-tuning for ``finetune`` (tables saved, ``finetune.json`` written). A resumed run
    whose fine-tuning finished reads the record instead of fine-tuning twice."""
    from ..artifacts import read_json, write_json

    tc = cfg.train
    if tc.method_options.vertical_agent:
        train_vertical_agent(registry, cfg, rd, agents[0], seeds[0], hooks)
    if tc.method is not Method.FINETUNE:
        return {}
    path = rd.path / "finetune.json"
    if path.exists():
        return {int(r["seed"]): {k: v for k, v in r.items() if k != "seed"}
                for r in read_json(path, "fine-tuning record")["seeds"]}
    records = finetune_and_gate(hooks["make_vehicle"], hooks["make_simulator"], hooks["make_motion"], cfg.case, disc,
                                agents, seeds, tc.envs_per_seed, tc.method_options, cfg.eval, hooks["vehicle_params"],
                                hooks["validation_seed"], hooks["scenarios"], hooks["bodies"])
    for s, a in zip(seeds, agents):
        a.save(rd.tables(s))
    write_json(path, {"method": tc.method.value, "config": dataclasses.asdict(tc.method_options), "seeds": records})
    return {r["seed"]: {k: v for k, v in r.items() if k != "seed"} for r in records}


def train_vertical_agent(registry: Any, cfg: Any, rd: Any, template: Any, seed: int,
                         hooks: dict[str, Any]) -> None:
    """The run's vertical agent (``[train.method_options] vertical_agent``, :mod:`landing.learning.vertical`),
    trained once on the run's platform with the run's first seed and saved as ``vertical.npz``
    beside the tables (a resumed run that has it keeps it)."""
    import numpy as np

    from ..errors import ConfigError as _CE
    from ..learning.methods import setpoint_law
    from ..learning.vertical import VERTICAL_TABLES, VerticalSpec, heave_spread_m_s, train_vertical

    path = rd.path / f"{VERTICAL_TABLES}.npz"
    if path.exists():
        return
    if not hasattr(template, "q_a") or not hasattr(template, "begin_step"):
        raise _CE(f"train.method_options: vertical_agent is a Double Q agent beside the run's; the run's agent "
                  f"({cfg.component('agent')[0]!r}) has no tables to share its algorithm with; use --agent dq")
    case = cfg.case
    plat_name, plat_cfg = cfg.component("platform")
    probe = registry.build("platform_motion", plat_name, plat_cfg, n_envs=32, case=case)
    law = setpoint_law(cfg)
    spec = VerticalSpec.derived(case, law, heave_spread_m_s(probe, 32, seed=seed))
    # the run's Double Q algorithm and hyper-parameters; its terminal reward is not bootstrapped through
    # and its discount is the run's per second: gamma ** (agent steps a decision is held)
    config = dataclasses.replace(template.config, cut_bootstrap_on_done=True,
                                 gamma=template.config.gamma ** spec.decision_steps(case.f_ag_hz))
    agent = type(template)(config, spec.state_shape, spec.n_actions, np.ones(spec.n_steps),
                           meta={"case": case.name, "vertical_spec": spec.to_json()})
    record = train_vertical(hooks["make_vehicle"], case, law, agent, spec, seed)
    agent.meta["vertical_training"] = {"seed": seed, **record}
    agent.save(path)


def replace_failing(cfg: Any, out: Any, validation: dict[str, Any],
                    train_round: Callable[[Any, Any], None],
                    validate_seeds: Callable[[list[int]], dict[str, Any]]) -> dict[str, Any]:
    """The replacement gate of ``ensemble`` / ``robust`` (``replace_below`` > 0).

    The run's K seeds are validated; every seed whose validation success on some noiseless cell
    is below ``replace_below`` is rejected, and round r (at most ``replace_rounds``) trains
    ``ceil(missing x replace_oversample)`` new seeds (numbered on from the run's last, in the
    run folder's ``replace<r>/``, a training folder of its own), copies their tables into the
    run folder and validates them. The run's seeds are then the first K that pass, in seed
    order; if the budget runs out first, the best-validated rejected seeds fill the places
    (marked in the record). Returns the validation record with ``seeds`` the run's seeds,
    ``replacement`` the rounds, and ``left_out`` the validation of every seed not among them
    (failed, or passed beyond the K).

    ``train_round(round_cfg, folder)`` trains (or resumes) a round; ``validate_seeds(seeds)``
    validates seeds whose tables are in the run folder.
    """
    import math

    mc = cfg.train.method_options
    if mc.replace_below <= 0:
        return validation
    k = cfg.seeds
    results = dict(validation["seeds"])
    order = [int(s) for s in results]
    rounds: list[dict[str, Any]] = []
    next_seed = cfg.seed + k
    for r in range(1, mc.replace_rounds + 1):
        missing = k - sum(passes_gate(results[str(s)], mc.replace_below) for s in order)
        if missing <= 0:
            break
        m = math.ceil(missing * mc.replace_oversample)
        round_cfg = dataclasses.replace(cfg, seed=next_seed, seeds=m)
        new = list(range(next_seed, next_seed + m))
        train_round(round_cfg, out / f"replace{r}")
        got = validate_seeds(new)
        results.update(got)
        order += new
        next_seed += m
        rounds.append({"round": r, "seeds": new,
                       "passed": [s for s in new if passes_gate(got[str(s)], mc.replace_below)]})
    passed = [s for s in order if passes_gate(results[str(s)], mc.replace_below)]
    keep = passed[:k]
    failed_in = []
    if len(keep) < k:  # the budget is spent: the best of the rest, marked
        rest = sorted((s for s in order if s not in keep), key=lambda s: (-results[str(s)]["mean"], s))
        failed_in = rest[:k - len(keep)]
        keep = sorted(keep + failed_in)
    seeds = {str(s): results[str(s)] for s in keep}
    best = max(seeds, key=lambda s: (seeds[s]["mean"], -int(s)))
    return {**validation, "seeds": seeds, "selected_seed": int(best),
            "left_out": {str(s): results[str(s)] for s in order if s not in keep},
            "replacement": {"replace_below": mc.replace_below, "rounds": rounds, "trained": len(order),
                            "kept_below_gate": failed_in}}


def final_agent(registry: Any, cfg: Any, out: Any, validation: dict[str, Any],
                load_agent: Callable[..., tuple[Any, Any, Any, int]]) -> tuple[int | str, Any, Any, dict[str, Any]]:
    """The run's agent: the selected seed (``paper``, ``finetune``) or the validated seeds'
    ensemble, saved as ``seed_ensemble.npz`` beside the seeds' tables. Returns
    (label, discretizer, agent, record)."""
    from ..artifacts import RunDir
    from ..errors import ConfigError as _CE

    tc = cfg.train
    if not tc.method.forms_ensemble:
        seed = int(validation["selected_seed"])
        _, disc, agent, _ = load_agent(registry, out, seed)
        return seed, disc, agent, {}
    members = ensemble_members(validation, tc.method_options.member_min_validation)
    loaded = [load_agent(registry, out, s) for s in members]
    name, _ = cfg.component("agent")
    factory = registry.get("agent", name).factory
    if not hasattr(factory, "ensemble"):
        raise _CE(f"agent {name!r} cannot form an ensemble (its factory has no 'ensemble'); use --method paper")
    rule = tc.method_options.ensemble_rule or ("vote" if tc.method is Method.ROBUST else "mean")
    if "rule" in inspect.signature(factory.ensemble).parameters:
        agent = factory.ensemble([x[2] for x in loaded], rule=rule)
    elif rule == "mean":  # an agent plugin whose ensemble knows one rule: its own
        agent = factory.ensemble([x[2] for x in loaded])
    else:
        raise _CE(f"agent {name!r} forms ensembles by one rule only (its 'ensemble' takes no 'rule'); set "
                  f"[train.method_options] ensemble_rule = \"mean\"")
    agent.meta["ensemble_of"] = members
    if getattr(loaded[0][2], "vertical", None) is not None:  # the run's vertical agent flies with the ensemble
        agent.vertical = loaded[0][2].vertical
    agent.save(RunDir(out).tables("ensemble"))
    return "ensemble", loaded[0][1], agent, {"ensemble_of": members, "ensemble_rule": rule}
