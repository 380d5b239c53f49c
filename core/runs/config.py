"""The run file: TOML with one table per chosen component, resolved into a :class:`RunConfig`.

The run file is composed here, at the top: each layer owns its config dataclasses
(``VehicleConfig`` in landing.vehicle, ``TrainConfig`` in landing.learning, ``EvalConfig`` in
landing.evaluation, component configs in their plugins) and this module puts them together.
Precedence: CLI flags > file > defaults. Unknown keys are errors that list the valid ones;
types are checked against the dataclass annotations (:mod:`landing.tables`); values are
validated by each dataclass's ``__post_init__`` (raising ConfigError). The resolved config is
written back out as TOML into every run folder."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from ..case import DEFAULT_CASE, Scenario, TrainingCase, get_case
from ..errors import ConfigError
from ..evaluation.trials import MAX_TRIALS, EvalConfig
from ..learning.training import TrainConfig
from ..tables import coerce, deep_merge, from_dict, to_dict
from ..types import HUMMINGBIRD, VehicleParams
from ..vehicle.body import body_spec, body_table, resolve_body
from ..vehicle.simulated import VehicleConfig

__all__ = ["RunConfig", "load_run_config", "overlay_conditions"]


@dataclass(frozen=True, kw_only=True)
class RunConfig:
    """Everything one run uses. Component tables live in ``components``:
    ``{"sim": ("mujoco", MujocoConfig(...)), "agent": ("dq", DQConfig(...)), ...}``."""

    case: TrainingCase
    seed: int = 0
    seeds: int = 4
    validation_trials: int = 30
    components: dict[str, tuple[str, Any]] = field(default_factory=dict)
    train: TrainConfig = field(default_factory=TrainConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    vehicle: VehicleConfig = field(default_factory=VehicleConfig)
    body: VehicleParams = HUMMINGBIRD
    true_body: VehicleParams = HUMMINGBIRD
    scenarios: tuple[Scenario, ...] | None = None

    @property
    def eval_scenarios(self) -> list[Scenario]:
        """The scenarios of validation and evaluation: ``[[eval.scenarios]]``, else the case's."""
        return list(self.scenarios) if self.scenarios is not None else list(self.case.scenarios)

    def component(self, slot: str) -> tuple[str, Any]:
        return self.components[slot]

    def to_toml_dict(self) -> dict[str, Any]:
        # a case renamed in [case_overrides] is written as the default preset plus overrides (with
        # its name), so the run folder's config.toml loads again
        preset = self.case.name if self.case.name in _preset_names() else DEFAULT_CASE
        out: dict[str, Any] = {"case": preset, "seed": self.seed, "seeds": self.seeds,
                               "validation_trials": self.validation_trials}
        base = get_case(preset)
        over = {k: v for k, v in to_dict(self.case).items() if v != to_dict(getattr(base, k))}
        from ..learning.methods import METHOD_DEFAULTS

        for table, key in METHOD_DEFAULTS.get(self.train.method.value, {}):
            if table == "case_overrides":  # explicit, or reloading would take the method's default
                over[key] = to_dict(getattr(self.case, key))
        if over:
            out["case_overrides"] = over
        for slot, (name, cfg) in self.components.items():
            out[slot] = {name: to_dict(cfg)}
        out["train"] = to_dict(self.train)
        out["eval"] = {k: v for k, v in to_dict(self.eval).items() if k not in ("vehicle", "noise_levels")}
        from ..noise import to_table

        out["eval"]["noise"] = to_table(self.eval.noise, self.eval.noise_levels)
        if self.scenarios is not None:
            out["eval"]["scenarios"] = [{"name": s.name, "motion": s.motion, **dict(s.params),
                                         **({"vehicle": dict(s.vehicle)} if s.vehicle else {}),
                                         **({"noise": {n: lv.as_dict() for n, lv in s.noise}} if s.noise else {}),
                                         **({"start_height_m": s.start_height_m} if s.start_height_m is not None
                                            else {})}
                                        for s in self.scenarios]
        out["vehicle"] = to_dict(self.vehicle)
        # the bodies fully resolved, so the run folder says what flew even if presets change
        out["vehicle"]["body"] = body_table(self.body)
        out["vehicle"].pop("true_body", None)
        if self.true_body != self.body:
            out["vehicle"]["true_body"] = body_table(self.true_body)
        return out


def _preset_names() -> list[str]:
    from ..case import PRESETS

    return list(PRESETS)


SLOTS = {"sim": "simulator", "agent": "agent", "controller": "controller", "platform": "platform_motion",
         "discretizer": "discretizer", "io": "vehicle_io"}


MAX_SEEDS = 1000  # seeds trained in one run
MAX_SEED = 10 ** 9  # seeds (and --eval-seed) are non-negative: numpy's SeedSequence takes no negative entropy
TOP_KEYS = {"case", "seed", "seeds", "validation_trials", "case_overrides", "train", "eval", "vehicle", *SLOTS}


def load_run_config(registry: Any, data: dict[str, Any], choices: dict[str, str | None],
                    overrides: dict[str, Any]) -> RunConfig:
    """Resolve a run config: defaults < ``data`` (a parsed TOML file) < CLI ``choices``/``overrides``.

    Args:
        choices: slot -> component name from the CLI (None: from the file, else the default).
        overrides: top-level values from the CLI (case, seed, seeds).
    """
    unknown = sorted(set(data) - TOP_KEYS)
    if unknown:
        raise ConfigError(f"unknown key '{unknown[0]}' in the config file (valid: {', '.join(sorted(TOP_KEYS))})")
    from ..learning.methods import with_method_defaults

    cli_train = overrides.get("train") or {}
    sim_table = data.get("sim")
    sim_name = choices.get("sim") or (next(iter(sim_table)) if isinstance(sim_table, dict) and sim_table else "mujoco")
    features = registry.components.get("simulator", {}).get(sim_name)
    data, method_filled = with_method_defaults(data, cli_train if isinstance(cli_train, dict) else {},
                                               features.features if features is not None else frozenset())
    case_name = overrides.get("case") or data.get("case") or DEFAULT_CASE
    if not isinstance(case_name, str):
        raise ConfigError(f"case must be a string, got {case_name!r}")
    case = get_case(case_name)
    if "case_overrides" in data:
        if not isinstance(data["case_overrides"], dict):
            raise ConfigError(f"[case_overrides] must be a table of TrainingCase settings, "
                              f"got {data['case_overrides']!r}")
        merged = {**to_dict(case), **data["case_overrides"]}
        merged.pop("weights", None)
        weights = data["case_overrides"].get("weights")
        case = from_dict(TrainingCase, {k: v for k, v in merged.items() if k != "weights"}, "case_overrides")
        if weights is not None:
            from ..case import RewardWeights

            case = case.replace(weights=from_dict(RewardWeights, weights, "case_overrides.weights"))
    defaults = {"sim": "mujoco", "agent": "dq", "platform": "rpm", "discretizer": "curriculum"}
    components: dict[str, tuple[str, Any]] = {}
    for slot, kind in SLOTS.items():
        table = data.get(slot, {})
        if not isinstance(table, dict):
            raise ConfigError(f"[{slot}] must be a table like [{slot}.NAME]")
        if len(table) > 1:
            raise ConfigError(f"[{slot}] has several components ({', '.join(table)}); choose one")
        if table and not isinstance(next(iter(table.values())), dict):
            raise ConfigError(f"[{slot}.{next(iter(table))}] must be a table of the component's settings, "
                              f"got {next(iter(table.values()))!r}")
        cli_params: dict[str, Any] = {}
        choice = choices.get(slot)
        if choice and slot == "platform" and ":" in choice:  # --platform NAME:KEY=VALUE,KEY=VALUE
            from ..scenarios import parse_component

            choice, cli_params = parse_component(choice, "--platform")
        name = choice or (next(iter(table)) if table else defaults.get(slot))
        if name is None:
            continue
        comp = registry.get(kind, name)
        section = table.get(name, {}) if table and next(iter(table)) == name else {}
        if cli_params:  # the command line's keys over the file's table of the same component
            section = deep_merge(section, cli_params)
        components[slot] = (name, from_dict(comp.config_type, section, f"{slot}.{name}"))
    top = {}
    for key in ("seed", "seeds", "validation_trials"):
        value = overrides.get(key) if overrides.get(key) is not None else data.get(key)
        if value is not None:
            top[key] = coerce(value, int, key)
    if not 0 <= top.get("seed", 0) <= MAX_SEED:  # the trial streams are seeded with seed + offsets
        raise ConfigError(f"seed = {top['seed']} must be in 0..{MAX_SEED}")
    if top.get("seeds", 4) < 1:
        raise ConfigError(f"seeds = {top['seeds']} must be >= 1")
    if top.get("seeds", 4) > MAX_SEEDS:
        raise ConfigError(f"seeds = {top['seeds']} must be in 1..{MAX_SEEDS} (each seed is a training of its own)")
    if top.get("validation_trials", 30) < 1:
        raise ConfigError(f"validation_trials = {top['validation_trials']} must be >= 1")
    if top.get("validation_trials", 30) > MAX_TRIALS:
        raise ConfigError(f"validation_trials = {top['validation_trials']} must be in 1..{MAX_TRIALS}")
    vehicle = from_dict(VehicleConfig, _table(data, "vehicle"), "vehicle")
    body = resolve_body(registry, vehicle.body, HUMMINGBIRD, "vehicle.body")
    from ..learning.methods import scale_method_wind

    data = scale_method_wind(data, method_filled, case, body)  # the wind's share of the case's authority
    train = from_dict(TrainConfig, {**_table(data, "train"), **overrides.get("train", {})}, "train")
    true_body = resolve_body(registry, vehicle.true_body, body, "vehicle.true_body")
    # what was resolved is what the config says from now on (a run folder records the bodies)
    vehicle = dataclasses.replace(vehicle, body=body_spec(body),
                                  true_body=body_spec(true_body) if true_body != body else None)
    eval_table = {**_table(data, "eval"), **overrides.get("eval", {})}
    if "vehicle" in eval_table:
        raise ConfigError("unknown key 'eval.vehicle': the simulated vehicle is configured once, in [vehicle]")
    scen_tables = eval_table.pop("scenarios", None)
    if "noise_levels" in eval_table:
        raise ConfigError("unknown key 'eval.noise_levels': define a noise level as [eval.noise.NAME]")
    noise_levels: tuple[Any, ...] = ()
    if isinstance(eval_table.get("noise"), dict):  # [eval.noise] levels = "..." and [eval.noise.NAME] levels
        from ..noise import parse_table

        spec, noise_levels = parse_table(eval_table.pop("noise"), "eval.noise")
        eval_table["noise"] = spec if spec is not None else EvalConfig().noise
    noise_spec = eval_table.pop("noise", EvalConfig().noise)
    ev = from_dict(EvalConfig, eval_table, "eval")
    ev = dataclasses.replace(ev, vehicle=vehicle, noise=noise_spec, noise_levels=noise_levels)
    if case.f_ag_hz > vehicle.sensing_rate_hz:
        raise ConfigError(f"vehicle.sensing_rate_hz = {vehicle.sensing_rate_hz:g} must be >= the agent frequency "
                          f"f_ag = {case.f_ag_hz:g} Hz of case '{case.name}' (the agent acts on sensed states)")
    scenarios = None
    if scen_tables is not None:
        if not isinstance(scen_tables, list) or not scen_tables:
            raise ConfigError("eval.scenarios must be a non-empty array of tables ([[eval.scenarios]] with name, "
                              "motion and the motion's keys)")
        from ..scenarios import scenario_from_table

        scenarios = tuple(scenario_from_table(registry, case, t, i) for i, t in enumerate(scen_tables))
        names = [s.name for s in scenarios]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ConfigError(f"eval.scenarios: the name '{dup[0]}' is used twice")
    return RunConfig(case=case, components=components, train=train, eval=ev, vehicle=vehicle, body=body,
                     true_body=true_body, scenarios=scenarios, **top)


def _table(data: dict[str, Any], key: str) -> dict[str, Any]:
    value = data.get(key, {})
    if not isinstance(value, dict):
        raise ConfigError(f"[{key}] must be a table of settings, got {value!r}")
    return value


def overlay_conditions(registry: Any, cfg: RunConfig, data: dict[str, Any], where: str = "--config") -> RunConfig:
    """``cfg`` with a conditions file's ``[vehicle...]`` and ``[eval...]`` tables laid over it.

    What ``landing eval RUN --config FILE`` uses: the run keeps its case, components and tables;
    the file changes the conditions it is evaluated under (a ``body`` or ``true_body`` table
    replaces the run's whole; other tables merge key by key).
    """
    extra = sorted(set(data) - {"vehicle", "eval"})
    if extra:
        raise ConfigError(f"{where}: key '{extra[0]}' cannot change an evaluation; a conditions file sets only "
                          f"[vehicle...] and [eval...] tables")
    from ..noise import check_observer_table

    check_observer_table(_table(data, "vehicle").get("observer"), f"{where}: [vehicle.observer]")
    merged = cfg.to_toml_dict()
    for key in ("vehicle", "eval"):
        table = _table(data, key)
        base = merged.setdefault(key, {})
        for k, v in table.items():
            if k in ("body", "true_body", "scenarios") or not (isinstance(v, dict) and isinstance(base.get(k), dict)):
                base[k] = v
            else:
                base[k] = deep_merge(base[k], v)
    return load_run_config(registry, merged, {}, {})
