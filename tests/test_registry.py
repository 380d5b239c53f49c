"""The plugin contract: registry building, errors, and meta-tests over hookspecs and packaging."""

from __future__ import annotations

import ast
import dataclasses
import importlib.metadata
import inspect
import tomllib
from pathlib import Path

import pytest

import landing
from landing import hookspecs
from landing.errors import PluginError, UnknownComponentError
from landing.registry import build_registry

ROOT = Path(__file__).resolve().parents[1]


@dataclasses.dataclass(frozen=True)
class _Cfg:
    x: int = 1


class _PluginA:
    __name__ = "plugin_a"

    @landing.hookimpl
    def landing_register_simulators(self, register):
        register("fake", _Cfg, lambda cfg, **kw: ("built", cfg, kw))


class _PluginB:
    __name__ = "plugin_b"

    @landing.hookimpl
    def landing_register_simulators(self, register):
        register("fake", _Cfg, lambda cfg, **kw: None)


def test_unknown_name_lists_the_available_ones():
    reg = build_registry(entry_points=False, plugins=[_PluginA()])
    with pytest.raises(UnknownComponentError, match=r"unknown simulator 'mujuco' \(available: fake\)"):
        reg.get("simulator", "mujuco")


def test_build_passes_config_and_context():
    reg = build_registry(entry_points=False, plugins=[_PluginA()])
    tag, cfg, kw = reg.build("simulator", "fake", n_envs=3)
    assert tag == "built" and cfg == _Cfg() and kw == {"n_envs": 3}


def test_duplicate_names_are_rejected_naming_both_plugins():
    with pytest.raises(PluginError, match="registered twice: by plugin_a and by plugin_b"):
        build_registry(entry_points=False, plugins=[_PluginA(), _PluginB()])


def test_misspelt_hook_is_rejected():
    class Bad:
        @landing.hookimpl
        def landing_register_simulator(self, register):  # missing the s
            pass

    with pytest.raises(PluginError, match="landing_register_simulator"):
        build_registry(entry_points=False, plugins=[Bad()])


def test_registry_is_frozen(registry):
    with pytest.raises(TypeError):
        registry.components["simulator"]["x"] = None  # type: ignore[index]


def test_in_tree_components_found_through_entry_points(registry):
    expected = {"simulator": {"mujoco", "pybullet", "jsbsim"}, "platform_motion": {"static", "rpm", "eight"},
                "discretizer": {"curriculum"}, "agent": {"dq"}, "controller": {"pi"}, "vehicle_io": {"mavlink", "sim"}}
    for kind, names in expected.items():
        assert names <= set(registry.names(kind)), kind


def test_every_hookspec_is_documented_and_implemented():
    specs = [f for name, f in inspect.getmembers(hookspecs, inspect.isfunction) if name.startswith("landing_register")]
    assert len(specs) == len(hookspecs.KINDS) + 1  # one per component kind, plus commands
    reg = build_registry()
    for f in specs:
        assert f.__doc__ and len(f.__doc__.split()) > 15, f"{f.__name__} has no contract docstring"
        assert list(inspect.signature(f).parameters) == ["register"]
    for kind in hookspecs.KINDS:
        assert reg.names(kind), f"no in-tree plugin implements the {kind} hook"
    assert reg.commands, "no plugin registers a command"


def _pyproject():
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_every_entry_point_loads_and_matches_plugins_folder():
    eps = {ep.name: ep for ep in importlib.metadata.entry_points(group="landing")}
    folders = {p.name for p in (ROOT / "plugins").iterdir() if (p / "__init__.py").exists()}
    declared = set(_pyproject()["project"]["entry-points"]["landing"])
    assert declared == folders
    assert folders <= set(eps)
    for name in folders:
        assert eps[name].load().__name__ == f"landing.plugins.{name}"


def test_packages_list_matches_plugins_folder():
    packages = set(_pyproject()["tool"]["setuptools"]["packages"])
    folders = {f"landing.plugins.{p.name}" for p in (ROOT / "plugins").iterdir() if (p / "__init__.py").exists()}
    core = {f"landing.{p.name}" for p in (ROOT / "core").iterdir() if (p / "__init__.py").exists()}
    assert folders | core | {"landing", "landing.plugins"} == packages


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            out.add(("." * node.level) + (node.module or ""))
    return out


def test_core_imports_no_plugin():
    for path in (ROOT / "core").glob("*.py"):
        bad = {m for m in _imports(path) if "plugins" in m}
        assert not bad, f"{path.name} imports {bad}"


def test_plugins_do_not_import_each_other_or_heavy_backends_at_top_level():
    heavy = {"mujoco", "pybullet", "jsbsim", "pymavlink", "matplotlib", "ray"}
    for pkg in (ROOT / "plugins").iterdir():
        for path in pkg.glob("*.py"):
            tree = ast.parse(path.read_text())
            for node in tree.body:  # module level only
                names = []
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0:
                    names = [node.module or ""]
                for n in names:
                    assert n.split(".")[0] not in heavy, f"{path} imports {n} at module level"
                    assert not (n.startswith("landing.plugins.") and not n.startswith(f"landing.plugins.{pkg.name}")), \
                        f"{path} imports another plugin: {n}"


def test_listing_plugins_imports_no_physics_engine():
    import subprocess
    import sys

    code = ("import sys; from landing.registry import build_registry; build_registry(); "
            "print(','.join(m for m in ('mujoco', 'pybullet', 'jsbsim', 'pymavlink') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == ""
