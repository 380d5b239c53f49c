"""How a run trains: the methods (``--method``) and what each sets by default.

``paper`` is METHOD.md's training exactly (the curriculum of :mod:`landing.learning.training`,
nothing after it). ``ensemble`` and ``robust`` train the same curriculum per seed and form an
ensemble of the validated seeds; ``robust`` (``landing run``'s default) also trains each seed
with a finer final curriculum step, per-episode randomization of latency, wind and mass,
exploration in the later steps and per-seed batching (:data:`METHOD_DEFAULTS`); ``finetune``
adds the 2D fine-tuning phase (:mod:`landing.learning.finetune`). :class:`MethodConfig` holds the
settings of ``[train.method_options]``. What the methods do after the curriculum (gates,
replacement, the ensemble) is composed with the evaluation in :mod:`landing.runs.selection`."""

from __future__ import annotations

import copy
import math
import enum
from dataclasses import dataclass
from typing import Any

from ..errors import ConfigError
from ..types import PlatformGeometry
from .descent import PAPER_LAW, SetpointLaw

__all__ = ["Method", "MethodConfig"]


class Method(enum.Enum):
    """How a run trains and picks its agent.

    ``paper``: METHOD.md exactly; the best seed on validation is the run's agent.
    ``ensemble``: the same curriculum per seed; the run's agent is greedy on the mean of the Q
    values of the seeds that pass validation (``member_min_validation``; the best always does).
    ``finetune``: the curriculum, then the validation-gated 2D fine-tuning phase (measured
    worse than ``paper``: bench/results/finetune_ft320_s8_gate.json; kept for the ablation).
    ``robust`` (``landing run``'s default): the validated seeds' majority vote (``ensemble_rule``),
    its seeds trained with a finer final curriculum step, per-episode randomization of sensing
    latency, wind and mass, and exploration in the curriculum's later steps
    (:data:`METHOD_DEFAULTS`; docs/RESULTS.md has the ablation that chose it). Both ensemble
    methods can replace seeds that fail a validation gate (``replace_below``).
    """

    PAPER = "paper"
    ENSEMBLE = "ensemble"
    FINETUNE = "finetune"
    ROBUST = "robust"

    @property
    def forms_ensemble(self) -> bool:
        return self in (Method.ENSEMBLE, Method.ROBUST)


# What a method sets where neither the run file nor the CLI did, as TOML paths. A randomize
# table given in the file replaces the method's whole (no merge: the user's draws are theirs).
_ROBUST_RANDOMIZE = {
    "observer": {"delay_samples": {"integers": [0, 2]}},  # 0-20 ms of latency (the suite holds out 40 ms)
    # suite: 2-5 m/s + gusts; the bound is scaled to the case and body (robust_wind_speed_max_m_s)
    "wind": {"speed_m_s": {"uniform": [0.0, 2.0]}, "direction_deg": {"uniform": [0.0, 360.0]}},
    "body": {"mass_kg": {"scale": [0.9, 1.1]}},  # suite: +-20 %
}
ROBUST_WIND_M_S = 2.0  # the robust method's wind bound on the paper's simulation case and the Hummingbird


def lateral_authority_share(case: Any, body: Any, wind_m_s: float) -> float:
    """The share of the case's lateral authority (g tan theta_max, the acceleration its largest
    attitude set-point gives) that the rotor drag of a hovering ``body`` in a wind of
    ``wind_m_s`` takes: n c_d w_hover |v| / m over g tan theta_max (rotor drag is linear in
    the air speed; a body's own quadratic drag is left out)."""
    from ..case import G_FORMULA_M_S2

    n = len(body.rotor_angles_rad)
    w_hover = math.sqrt(body.mass_kg * G_FORMULA_M_S2 / (n * body.rotor_force_constant_n_s2))
    drag_m_s2 = n * body.rotor_drag_coefficient * w_hover * wind_m_s / body.mass_kg
    return drag_m_s2 / (G_FORMULA_M_S2 * math.tan(case.theta_max_rad))


def robust_wind_speed_max_m_s(case: Any, body: Any) -> float:
    """The robust method's wind bound for ``case`` and ``body``: the wind whose drag takes the
    same share of the lateral authority as :data:`ROBUST_WIND_M_S` on the paper's simulation case
    with the Hummingbird (10.6 %). 2 m/s there; 0.50 m/s on the hardware case, whose 5.6 deg
    attitude limit 2 m/s of wind would take 43 % of (its seeds then never met a step's criterion:
    docs/RESULTS.md, the default method on the hardware case)."""
    from ..case import DEFAULT_CASE, get_case
    from ..types import HUMMINGBIRD

    reference = lateral_authority_share(get_case(DEFAULT_CASE), HUMMINGBIRD, 1.0)
    return ROBUST_WIND_M_S * reference / lateral_authority_share(case, body, 1.0)


# exploration in the curriculum steps after the first (the paper: none, METHOD.md A10): greedy
# later steps leave the finer steps' fast states to the transferred values, and a seed can keep
# a limit cycle of +-0.4 m about the centre that lands beside the platform (docs/RESULTS.md)
ROBUST_LATER_STEPS_EPSILON = 0.1


METHOD_DEFAULTS: dict[str, dict[tuple[str, str], Any]] = {
    "paper": {},
    "finetune": {},
    "ensemble": {("train", "envs_per_seed"): 16},
    "robust": {("train", "envs_per_seed"): 16, ("case_overrides", "extra_curriculum_steps"): 1,
               ("train", "randomize"): _ROBUST_RANDOMIZE,
               ("train", "later_steps_epsilon"): ROBUST_LATER_STEPS_EPSILON,
               # a bound on a run's time: with exploration a seed's final step can run on (one of 33
               # passed 8,000 episodes; the slowest of the 24 in bench/results needed 4,830 in a step)
               ("train", "max_episodes_per_step"): 6000,
               # each seed in a simulator of its own, seeds side by side in worker processes
               ("train", "batching"): "per-seed"},
}


def with_method_defaults(data: dict[str, Any], cli_train: dict[str, Any],
                         sim_features: frozenset[str] = frozenset({"mass-properties"})
                         ) -> tuple[dict[str, Any], set[tuple[str, str]]]:
    """``data`` (a parsed run file) with its method's defaults filled in where neither the
    file nor the CLI (``cli_train``: the CLI's [train] values) set them, and the (table, key)
    pairs filled. A simulator without the ``mass-properties`` feature (JSBSim) trains without
    the default mass draws."""
    file_train = data.get("train", {})
    method = cli_train.get("method", file_train.get("method", Method.PAPER.value) if isinstance(file_train, dict)
                           else Method.PAPER.value)
    defaults = METHOD_DEFAULTS.get(method) if isinstance(method, str) else None
    if not defaults:  # the paper, or not ours to judge (the config loader names a bad method)
        return data, set()
    out, filled = dict(data), set()
    for (table, key), value in defaults.items():
        current = out.get(table, {})
        if not isinstance(current, dict) or key in current or (table == "train" and key in cli_train):
            continue
        value = copy.deepcopy(value)
        if key == "randomize" and "mass-properties" not in sim_features:
            value.pop("body", None)
        out[table] = {**current, key: value}
        filled.add((table, key))
    return out, filled


def scale_method_wind(data: dict[str, Any], filled: set[tuple[str, str]], case: Any, body: Any) -> dict[str, Any]:
    """``data`` with the wind draw the method filled in (``filled`` from
    :func:`with_method_defaults`) bounded by :func:`robust_wind_speed_max_m_s` for ``case`` and
    ``body``; a wind the run file or the CLI gave is theirs. The run folder records the bound."""
    if ("train", "randomize") not in filled:
        return data
    bound = robust_wind_speed_max_m_s(case, body)
    train = dict(data["train"])
    randomize = copy.deepcopy(train["randomize"])
    randomize["wind"]["speed_m_s"] = {"uniform": [0.0, bound]}
    train["randomize"] = randomize
    return {**data, "train": train}


def _real(v: Any) -> bool:
    """A number (bool excluded) for the range checks of :class:`MethodConfig`."""
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _integer(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


@dataclass(frozen=True, kw_only=True)
class MethodConfig:
    """Settings of the methods beyond the paper's (``[train.method_options]``).

    Attributes:
        member_min_validation: ``ensemble``: seeds whose mean validation success is below this
            are left out of the ensemble (the best seed is always in).
        episodes: 2D fine-tuning episodes per seed in one round (counted over its envs).
        epsilon: exploration rate of the fine-tuning episodes.
        gate_success: a seed whose mean 2D validation success is below this keeps fine-tuning.
        gate_trials: validation landings per scenario (noiseless) of the gate.
        gate_rounds: further fine-tuning rounds a seed may get from the gate (the budget).
        replace_below: ``ensemble`` / ``robust``: a seed whose validation success on any
            noiseless cell is below this is replaced by a newly trained seed (0: never); see
            :func:`replace_failing`.
        replace_rounds: rounds of replacement training at most (the budget).
        replace_oversample: each round trains this many new seeds per missing one.
        ensemble_rule: how the ensemble acts for its members: ``"vote"`` (the action most
            members choose) or ``"mean"`` (greedy on the mean Q); default (None): the method's,
            ``vote`` for ``robust`` and ``mean`` for ``ensemble``.
        attitude_mean_samples: the 2D landing flies the mean of the agent's last K attitude
            set-points (:class:`landing.learning.descent.SetpointLaw`); default (None): the
            method's, 2 for ``robust`` (with the capture), else 1, the paper's. Not for
            ``--method paper``, which always flies the paper's law.
        flare: the 2D landing's vertical set-point follows the flare profile instead of the
            constant v_z reference; default (None): off.
        flare_height_m: where the flare begins, above the touchdown height.
        level_off: below the flare height the tilt of the attitude set-point is limited to
            ``level_tilt_deg`` (docs/METHOD_VERTICAL.md); default (None): off.
        level_tilt_deg: the level-off's limit; default (None): the clean tilt limit (15 deg)
            less 1 deg.
        level_height_m: below this height above the touchdown height the level-off acts
            (default 0.1 m: twice the ~0.5 s the attitude needs at the paper's 0.1 m/s).
        landing_gate: below the flare height the descent holds while the observed horizontal
            state is outside the final goal cell (docs/METHOD_VERTICAL.md); default (None): off.
        gate_approach_s: with the gate, the descent from the start height reaches the gate
            height in this time (None: the paper's descent time, which leaves ~1.5 s to wait).
        gate_filter_s: time constant of the low-pass the gate's settled test reads (0: none).
        capture: below ``capture_height_m`` above the touchdown height the attitude set-point
            is the capture law's (the PI baseline's proportional cascade on the observed relative
            state) instead of the agent's (docs/METHOD_VERTICAL.md section 7); default (None): the
            method's, on for ``robust``, off for the others.
        capture_height_m: where the capture takes over (default 0.4 m: 4 s at the paper's descent).
        capture_velocity_gain_deg_per_m_s, capture_position_gain_per_s: the capture's k_v and k_p
            (default 18 deg per m/s and 2 /s: the natural frequency of the earlier 12 and 3, 2.5
            rad/s, at damping 0.62 instead of 0.41; the PI's cascade has 8 and 3;
            docs/METHOD_VERTICAL.md section 7).
        capture_rate_hz: the rate the capture is recomputed at (default 100: the vehicle's
            sensing rate, the agent still deciding at its own; 0: the agent's rate, at its
            decisions, the capture before RESULTS.md "The capture at 100 Hz"; section 7).
        capture_mean_samples: with the capture at 100 Hz, recompute it every k ticks from the
            mean of those k observations, advanced to the middle of its hold, and hold it (default
            5: 20 Hz updates, the set-point reversing at most 6 times per second under the paper's
            noise; 1: each tick's observation, the default before RESULTS.md "The capture from the
            mean of k ticks"; section 7).
        heave_tracking: the vertical set-point follows a heaving deck (section 8); default
            (None): off. heave_gain: its gain per agent step (default 0.2).
        deck_approach_height_m: the deck approach (section 8; 0, the default: off): above this
            height over the touchdown height the closing speed is at least the one that reaches
            it in time for the law's descent below it to land within the trial (at most 0.5 m/s).
            The PI beside the agent flies the same approach.
        deck_tilt: on a tilted deck, below ``deck_tilt_height_m`` over the touchdown height the
            attitude set-point makes at most the clean tilt limit less 2 deg (13 deg) with the
            deck's observed normal, yielding to the capture off the deck's centre (in full to
            0.15 m of horizontal offset, none beyond 0.25 m; docs/METHOD_VERTICAL.md section 9);
            default (None): the method's, on for ``robust`` (since docs/RESULTS.md "The deck-tilt
            bound yields off the centre"; in full it had cost landings on tilted decks that
            travel), off for the others. It acts only where the observation carries a deck
            attitude (a level deck never does). The PI beside the agent bounds its set-point alike.
        deck_tilt_height_m: where the deck-tilt bound acts (default 0.05 m: half a second before
            contact at the paper's 0.1 m/s, twice what the attitude loop needs; a lean toward a
            15 deg deck's normal accelerates the vehicle down its slope, and from 0.1 m the agent
            outran its own descent over the falling surface in 21 of 50 trials, docs/RESULTS.md).
        vertical_agent: a third 1-D Double Q agent learns the closing speed below the deck
            approach's height, timing the touchdown to the deck's heave (docs/METHOD_VERTICAL.md
            section 10, :mod:`landing.learning.vertical`); trained after the curriculum on the
            run's platform, which must heave; needs ``deck_approach_height_m`` > 0 and the dq
            agent. Default (None): off.
    """

    member_min_validation: float = 0.9
    episodes: int = 320
    epsilon: float = 0.05
    gate_success: float = 0.97
    gate_trials: int = 20
    gate_rounds: int = 2
    replace_below: float = 0.0
    replace_rounds: int = 2
    replace_oversample: float = 2.0
    ensemble_rule: str | None = None
    attitude_mean_samples: int | None = None
    flare: bool | None = None
    flare_height_m: float = 0.2
    level_off: bool | None = None
    level_tilt_deg: float | None = None
    level_height_m: float = 0.1
    landing_gate: bool | None = None
    gate_approach_s: float | None = None
    gate_filter_s: float = 0.0
    capture: bool | None = None
    capture_height_m: float = 0.4
    capture_velocity_gain_deg_per_m_s: float = 18.0
    capture_position_gain_per_s: float = 2.0
    capture_rate_hz: float = 100.0
    capture_mean_samples: int = 5
    heave_tracking: bool | None = None
    heave_gain: float = 0.2
    deck_approach_height_m: float = 0.0
    deck_tilt: bool | None = None
    deck_tilt_height_m: float = 0.05
    vertical_agent: bool | None = None

    def __post_init__(self) -> None:
        if self.vertical_agent is not None and not isinstance(self.vertical_agent, bool):
            raise ConfigError(f"train.method_options: vertical_agent = {self.vertical_agent!r} must be true or false "
                              f"(or left out: off)")
        if self.vertical_agent and not self.deck_approach_height_m > 0:
            raise ConfigError("train.method_options: vertical_agent acts below the deck approach's height; set "
                              "deck_approach_height_m = 1.0 (docs/METHOD_VERTICAL.md section 10)")
        for key, ok, allowed in (
                ("deck_tilt_height_m", lambda v: _real(v) and 0.0 < v <= 2.0, "in (0, 2] m"),
                ("deck_approach_height_m", lambda v: _real(v) and 0.0 <= v <= 10.0, "in [0, 10] m (0: no deck approach)"),
                ("heave_gain", lambda v: _real(v) and 0.0 < v <= 1.0, "in (0, 1]"),
                ("capture_velocity_gain_deg_per_m_s", lambda v: _real(v) and 0.0 < v <= 100.0, "in (0, 100] deg per m/s"),
                ("capture_position_gain_per_s", lambda v: _real(v) and 0.0 < v <= 100.0, "in (0, 100] per second"),
                ("capture_rate_hz", lambda v: _real(v) and (v == 0 or 10.0 <= v <= 1000.0),
                 "0 (the agent's rate) or in [10, 1000] Hz, e.g. 100 (the vehicle's sensing rate)"),
                ("capture_mean_samples", lambda v: _integer(v) and 1 <= v <= 100,
                 "an integer in 1..100 (1: the capture from each tick's observation)"),
                ("capture_height_m", lambda v: _real(v) and 0.0 < v <= 2.0, "in (0, 2] m"),
                ("level_height_m", lambda v: _real(v) and 0.0 < v <= 2.0, "in (0, 2] m")):
            if not ok(getattr(self, key)):
                raise ConfigError(f"train.method_options: {key} = {getattr(self, key)!r} must be {allowed}")
        if self.gate_approach_s is not None and (isinstance(self.gate_approach_s, bool) or not isinstance(
                self.gate_approach_s, (int, float)) or not 1.0 <= self.gate_approach_s <= 1000.0):
            raise ConfigError(f"train.method_options: gate_approach_s = {self.gate_approach_s!r} must be in "
                              f"[1, 1000] s (or left out: the paper's descent time)")
        if not (_real(self.gate_filter_s) and 0.0 <= self.gate_filter_s <= 10.0):
            raise ConfigError(f"train.method_options: gate_filter_s = {self.gate_filter_s!r} must be in [0, 10] s")
        for key in ("level_off", "landing_gate", "capture", "heave_tracking", "deck_tilt"):
            if getattr(self, key) is not None and not isinstance(getattr(self, key), bool):
                raise ConfigError(f"train.method_options: {key} = {getattr(self, key)!r} must be true or false (or "
                                  f"left out: off)")
        if self.level_tilt_deg is not None and (isinstance(self.level_tilt_deg, bool) or not isinstance(
                self.level_tilt_deg, (int, float)) or not 0.0 < self.level_tilt_deg < 90.0):
            raise ConfigError(f"train.method_options: level_tilt_deg = {self.level_tilt_deg!r} must be in (0, 90) deg "
                              f"(or left out: 14)")
        if self.attitude_mean_samples is not None and not (
                isinstance(self.attitude_mean_samples, int) and not isinstance(self.attitude_mean_samples, bool)
                and 1 <= self.attitude_mean_samples <= 16):
            raise ConfigError(f"train.method_options: attitude_mean_samples = {self.attitude_mean_samples!r} must be "
                              f"an integer in 1..16 (or left out: the method's)")
        if self.flare is not None and not isinstance(self.flare, bool):
            raise ConfigError(f"train.method_options: flare = {self.flare!r} must be true or false (or left out: the "
                              f"method's)")
        if not (isinstance(self.flare_height_m, (int, float)) and 0.0 < self.flare_height_m <= 2.0):
            raise ConfigError(f"train.method_options: flare_height_m = {self.flare_height_m!r} must be in (0, 2] m")
        if not 0.0 <= self.member_min_validation <= 1.0:
            raise ConfigError(f"train.method_options: member_min_validation = {self.member_min_validation} must be "
                              f"in [0, 1]")
        if not (isinstance(self.episodes, int) and self.episodes >= 1):
            raise ConfigError(f"train.method_options: episodes = {self.episodes!r} must be an integer >= 1")
        if not 0.0 <= self.epsilon <= 1.0:
            raise ConfigError(f"train.method_options: epsilon = {self.epsilon} must be in [0, 1]")
        if not 0.0 <= self.gate_success <= 1.0:
            raise ConfigError(f"train.method_options: gate_success = {self.gate_success} must be in [0, 1]")
        if not (isinstance(self.gate_trials, int) and self.gate_trials >= 1):
            raise ConfigError(f"train.method_options: gate_trials = {self.gate_trials!r} must be an integer >= 1")
        if not (isinstance(self.gate_rounds, int) and self.gate_rounds >= 0):
            raise ConfigError(f"train.method_options: gate_rounds = {self.gate_rounds!r} must be an integer >= 0")
        if not 0.0 <= self.replace_below <= 1.0:
            raise ConfigError(f"train.method_options: replace_below = {self.replace_below} must be in [0, 1] "
                              f"(0: never replace a seed)")
        if not (isinstance(self.replace_rounds, int) and not isinstance(self.replace_rounds, bool)
                and 0 <= self.replace_rounds <= 10):
            raise ConfigError(f"train.method_options: replace_rounds = {self.replace_rounds!r} must be an integer "
                              f"in 0..10")
        if self.ensemble_rule not in (None, "vote", "mean"):
            raise ConfigError(f"train.method_options: ensemble_rule = {self.ensemble_rule!r} must be 'vote' or "
                              f"'mean' (or left out: the method's)")
        if not 1.0 <= self.replace_oversample <= 10.0:
            raise ConfigError(f"train.method_options: replace_oversample = {self.replace_oversample} must be in "
                              f"[1, 10]")


def setpoint_law(cfg: Any) -> SetpointLaw:
    """The run's :class:`~landing.learning.descent.SetpointLaw`: ``--method paper`` flies the
    paper's; ``robust`` (the default of ``landing run``) the capture and the mean of two unless
    ``[train.method_options]`` says otherwise (docs/RESULTS.md "Touchdown quality: the
    capture"); the other methods the paper's unless asked. The flare, level-off and gate are
    options (measured to cost landings on the fast platforms); the touchdown height from the
    run's body and the deck."""
    tc = cfg.train
    mc = tc.method_options
    if tc.method is Method.PAPER:
        return PAPER_LAW
    robust = tc.method is Method.ROBUST  # its law: the capture and the mean of two (RESULTS.md, "the capture")
    k = mc.attitude_mean_samples if mc.attitude_mean_samples is not None else (2 if robust else 1)
    capture = mc.capture if mc.capture is not None else robust
    flare, level, gate, heave = bool(mc.flare), bool(mc.level_off), bool(mc.landing_gate), bool(mc.heave_tracking)
    deck_tilt = mc.deck_tilt if mc.deck_tilt is not None else robust
    if (k == 1 and not flare and not level and not gate and not capture and not heave and not mc.deck_approach_height_m
            and not deck_tilt):
        return PAPER_LAW
    return SetpointLaw.derived(cfg.case, attitude_mean_samples=k, flare=flare,
                               deck_top_m=PlatformGeometry().top_height_m,
                               vehicle_half_height_m=cfg.body.collision_bottom_m, flare_height_m=mc.flare_height_m,
                               level=level, gate=gate, level_tilt_deg=mc.level_tilt_deg,
                               level_height_m=mc.level_height_m, approach_s=mc.gate_approach_s if gate else None,
                               gate_filter_s=mc.gate_filter_s,
                               capture_height_m=mc.capture_height_m if capture else 0.0,
                               capture_velocity_gain_deg_per_m_s=mc.capture_velocity_gain_deg_per_m_s,
                               capture_position_gain_per_s=mc.capture_position_gain_per_s,
                               capture_rate_hz=mc.capture_rate_hz, capture_mean_samples=mc.capture_mean_samples,
                               heave_gain=mc.heave_gain if heave else 0.0,
                               approach_height_m=mc.deck_approach_height_m, deck_tilt=deck_tilt,
                               deck_tilt_height_m=mc.deck_tilt_height_m)


RUN_DEFAULT_METHOD = Method.ROBUST.value


def run_defaults(file_data: dict[str, Any], cli_train: dict[str, Any]) -> dict[str, Any]:
    """``landing run``'s [train] from the CLI, with the improved method chosen where neither
    the CLI nor the run file chose one (its settings follow from :data:`METHOD_DEFAULTS`)."""
    file_train = file_data.get("train", {})
    if "method" in cli_train or (isinstance(file_train, dict) and "method" in file_train):
        return dict(cli_train)
    return {**cli_train, "method": RUN_DEFAULT_METHOD}
