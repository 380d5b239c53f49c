"""landing: train, evaluate and deploy controllers that land a multi-rotor on a moving platform.

Plugins import only this package. Public API: ``hookimpl``, the Protocols and state types of
:mod:`landing.types`, the training case of :mod:`landing.case`, the errors, and
:func:`landing.registry.build_registry`.
"""

import os as _os
import sys as _sys

# headless offscreen rendering (render_mode="rgb_array", landing replay): MuJoCo picks its OpenGL
# when it is first imported; without a display, EGL (Mesa's software renderer on a machine
# without a GPU). Set MUJOCO_GL yourself to choose another (osmesa, glfw).
if "MUJOCO_GL" not in _os.environ and not _os.environ.get("DISPLAY") and "mujoco" not in _sys.modules:
    _os.environ["MUJOCO_GL"] = "egl"

from . import _legacy  # noqa: E402
from .case import PRESETS, RewardWeights, Scenario, TrainingCase, get_case
from .errors import (
    ArtifactError,
    ConfigError,
    FeatureError,
    LandingError,
    LinkError,
    MissingDependencyError,
    PluginError,
    UnknownComponentError,
)
from .hookspecs import hookimpl
from .types import (
    HUMMINGBIRD,
    MAX_DECK_TILT_DEG,
    Agent,
    BodyWrench,
    Controller,
    Discretizer,
    FlightController,
    PlatformGeometry,
    PlatformMotion,
    PlatformState,
    RelativeState,
    Setpoints,
    Simulator,
    ContactForces,
    VehicleIO,
    VehicleParams,
    VehicleState,
    check_deck_tilt,
    check_simulator_context,
    deck_tilt_deg,
)

__version__ = "0.1.0"

_legacy.install()  # the flat core's module paths (landing.env, landing.run, ...) stay importable

__all__ = [
    "hookimpl",
    "PRESETS",
    "RewardWeights",
    "Scenario",
    "TrainingCase",
    "get_case",
    "ArtifactError",
    "ConfigError",
    "FeatureError",
    "LandingError",
    "LinkError",
    "MissingDependencyError",
    "PluginError",
    "UnknownComponentError",
    "HUMMINGBIRD",
    "MAX_DECK_TILT_DEG",
    "Agent",
    "BodyWrench",
    "Controller",
    "Discretizer",
    "FlightController",
    "PlatformGeometry",
    "PlatformMotion",
    "PlatformState",
    "RelativeState",
    "Setpoints",
    "Simulator",
    "ContactForces",
    "VehicleIO",
    "VehicleParams",
    "VehicleState",
    "check_simulator_context",
    "check_deck_tilt",
    "deck_tilt_deg",
]
