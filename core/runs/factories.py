"""What a run's config builds and loads: simulator and platform-motion factories for the
trials, the believed and true bodies of a scenario, the scenarios by name, the episode log's
columns, an agent from a run folder (:func:`load_agent`), the conditions and provenance recorded
with results, and the seed offsets that keep validation and evaluation draws disjoint."""

from __future__ import annotations

import platform as _platform
import subprocess
from pathlib import Path
from typing import Any, Callable

from ..artifacts import RunDir, read_json
from ..case import Scenario, TrainingCase
from ..errors import ArtifactError, ConfigError
from ..learning.training import EPISODE_FIELDS
from ..scenarios import motion_config, resolve_scenario
from ..tables import load_toml
from ..types import HUMMINGBIRD, PlatformGeometry, VehicleParams
from ..vehicle.body import resolve_body
from .config import RunConfig, load_run_config
from .integrity import check_finished_seed, check_trained_for

__all__ = ["load_agent", "provenance", "simulator_factory", "motion_factory"]


VEHICLE = HUMMINGBIRD  # the default body (a run's own is RunConfig.body / true_body)


VALIDATION_SEED_OFFSET = 10_007  # validation trials use seed streams disjoint from the evaluation's


EVAL_SEED_OFFSET = 20_011


def provenance() -> dict[str, Any]:
    """Code version and machine, so a table can be traced to what produced it."""
    from .. import __version__

    try:
        sha = subprocess.run(["git", "describe", "--always", "--dirty"], capture_output=True, text=True, timeout=5,
                             cwd=Path(__file__).resolve().parent).stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        sha = None
    import os

    return {"landing_version": __version__, "git": sha, "python": _platform.python_version(),
            "machine": f"{_platform.machine()} {os.cpu_count()} cores, {_platform.system()} {_platform.release()}"}


def simulator_factory(registry: Any, cfg: RunConfig, case: TrainingCase,
                      sim: tuple[str, Any] | None = None) -> Callable[..., Any]:
    """``make(n, body=None)``: n environments of the physics' body (default the run's true body)."""
    name, sim_cfg = sim or cfg.component("sim")
    comp = registry.get("simulator", name)
    geometry = PlatformGeometry(size_xy_m=case.platform_size_m)

    def make(n: int, body: VehicleParams | None = None) -> Any:
        return comp.build(sim_cfg, n_envs=n, vehicle=body or cfg.true_body, platform=geometry,
                          timestep_s=cfg.vehicle.timestep_s, gravity_m_s2=cfg.vehicle.gravity_m_s2, seed=cfg.seed)

    return make


def motion_factory(registry: Any, case: TrainingCase) -> Callable[[Scenario, int], Any]:
    """Builds a scenario's platform motion for n environments. A scenario with its own start
    height (``start_height_m``) builds its motion with that start, so a deck motion checks its
    heave against the height the trials start from (the fly zone's limit)."""
    def make(scen: Scenario, n: int) -> Any:
        config = motion_config(registry, scen.motion, scen.motion_config, f"scenario '{scen.name}'")
        c = case
        if scen.start_height_m is not None:
            c = case.replace(z_init_eval_m=scen.start_height_m, z_init_train_m=scen.start_height_m)
        try:  # a deck's limits are checked against the case's heights here: name the scenario
            return registry.build("platform_motion", scen.motion, config, n_envs=n, case=c)
        except ConfigError as exc:
            raise ConfigError(f"scenario '{scen.name}': {exc}") from None

    return make


def body_resolver(registry: Any, cfg: RunConfig) -> Callable[[Any], tuple[VehicleParams, VehicleParams]]:
    """Maps a (scenario's) vehicle config to the bodies (believed, flown)."""
    def resolve(vconfig: Any) -> tuple[VehicleParams, VehicleParams]:
        body = resolve_body(registry, vconfig.body, HUMMINGBIRD, "vehicle.body")
        if vconfig.true_body is None:
            return body, body
        return body, resolve_body(registry, vconfig.true_body, body, "vehicle.true_body")

    return resolve


def scenarios_of(registry: Any, cfg: RunConfig, names: list[str] | list[Scenario] | None) -> list[Scenario]:
    """Scenario objects from names (the run's ``[[eval.scenarios]]``, the case's, or motions)."""
    if names is None:
        return cfg.eval_scenarios
    defined = {s.name: s for s in cfg.scenarios or ()}
    return [n if isinstance(n, Scenario) else resolve_scenario(registry, cfg.case, n, defined) for n in names]


def episode_fields(cfg: RunConfig) -> tuple[str, ...]:
    """The episode log's columns: the paper's, plus one per randomized condition (its draw)."""
    return EPISODE_FIELDS + tuple(f"rand.{g}.{k}" for g, k, _ in cfg.train.randomize.items())


def load_agent(registry: Any, run_dir: Path, seed: int | str | None = None) -> tuple[RunConfig, Any, Any, int | str]:
    """Load a run's config, discretizer and one seed's agent (default: the run's agent, which
    is "ensemble" for a run of the ensemble method)."""
    rd = RunDir(run_dir)
    cfg = load_run_config(registry, load_toml(rd.config), {}, {})
    if seed is None:
        summary = read_json(rd.summary, "run summary") if rd.summary.exists() else {}
        seed = summary.get("selected_seed")
        if seed is None:
            trained = rd.trained_seeds()
            if not trained:
                raise ArtifactError(f"{rd.path} holds no trained tables (seed_*.npz); train first")
            seed = trained[0]
    check_finished_seed(rd, seed)  # not a training still running or killed (landing.runs.integrity)
    disc_name, disc_cfg = cfg.component("discretizer")
    disc = registry.build("discretizer", disc_name, disc_cfg, case=cfg.case)
    agent_name, _ = cfg.component("agent")
    agent = registry.get("agent", agent_name).factory.load(
        rd.tables(seed), expect={"case": cfg.case.name, "discretizer": disc_name,
                                 "state_shape": list(disc.state_shape),
                                 "shape": [*disc.state_shape, cfg.case.n_actions]})
    check_trained_for(agent, cfg.case, rd.tables(seed).with_suffix(".json"), rd.config)
    if cfg.train.method_options.vertical_agent:  # the run's learned vertical axis flies with every seed
        from ..learning.vertical import load_vertical

        vertical = load_vertical(registry.get("agent", agent_name).factory, rd.path)
        if vertical is None:
            raise ArtifactError(f"{rd.path} was trained with vertical_agent = true but holds no vertical.npz; "
                                f"finish the run with 'landing run ... --resume' or retrain")
        agent.vertical = vertical
    return cfg, disc, agent, seed


def conditions_json(cfg: RunConfig) -> dict[str, Any]:
    """What an evaluation flew besides its scenarios: the bodies and the vehicle tables."""
    from ..noise import NOISE_KEYS
    from ..tables import to_dict
    from ..vehicle.body import body_table

    vehicle = {k: v for k, v in to_dict(cfg.vehicle).items() if k not in ("body", "true_body")}
    # the noise flown is the level's, recorded per cell under "noise" (this is the training's)
    vehicle["observer"] = {k: v for k, v in vehicle["observer"].items() if k not in NOISE_KEYS}
    return {"body": body_table(cfg.body), "true_body": body_table(cfg.true_body), "vehicle": vehicle}


def check_scenarios(registry: Any, cfg: RunConfig, text: str | None) -> list[Scenario]:
    """The scenarios of a ``--scenarios`` value (None: the run's), validated before any work."""
    from ..scenarios import parse_scenario_list

    parsed = parse_scenario_list(registry, cfg.case, text, {s.name: s for s in cfg.scenarios or ()})
    return parsed if parsed is not None else cfg.eval_scenarios
