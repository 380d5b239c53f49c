"""Builds the plugin manager and the frozen registry. The only module that calls ``pm.hook``."""

from __future__ import annotations

import dataclasses
import importlib.metadata
import importlib.util
from dataclasses import dataclass, field
from types import MappingProxyType, ModuleType
from typing import Any, Callable, Iterable, Mapping

import pluggy

from . import hookspecs
from .errors import ConfigError, FeatureError, MissingDependencyError, PluginError, UnknownComponentError

__all__ = ["Component", "PluginInfo", "Registry", "build_registry", "KIND_LABELS"]

KIND_LABELS = {
    "simulator": "simulator",
    "platform_motion": "platform motion",
    "discretizer": "discretizer",
    "agent": "agent",
    "controller": "controller",
    "vehicle_io": "vehicle I/O",
    "vehicle": "vehicle",
    "flight_controller": "flight controller",
}


@dataclass(frozen=True)
class Component:
    """One registered component: its kind, name, config dataclass, factory and owner plugin."""

    kind: str
    name: str
    config_type: type
    factory: Callable[..., Any]
    plugin: str
    summary: str = ""
    features: frozenset[str] = frozenset()
    requires: tuple[tuple[str, str], ...] = ()  # (module the factory imports, what installs it)

    def default_config(self) -> Any:
        return self.config_type()

    def missing(self) -> list[str]:
        """What installs the modules the factory imports that are not installed (none imported)."""
        return sorted({hint for module, hint in self.requires if importlib.util.find_spec(module) is None})

    @property
    def installed(self) -> bool:
        return not self.missing()

    def check_installed(self) -> None:
        """Raise a one-line MissingDependencyError naming what to install, if anything is missing."""
        missing = self.missing()
        if missing:
            raise MissingDependencyError(
                f"{KIND_LABELS[self.kind]} '{self.name}' is not installed: pip install "
                f"{' '.join(repr(m) for m in missing)} (or choose another {KIND_LABELS[self.kind]})")

    def build(self, config: Any = None, **context: Any) -> Any:
        """Build the component with ``config`` (defaults if None) and the kind's context."""
        self.check_installed()
        if config is None:
            config = self.config_type()
        elif not isinstance(config, self.config_type):
            raise ConfigError(f"{KIND_LABELS[self.kind]} '{self.name}' expects a "
                              f"{self.config_type.__name__}, got {type(config).__name__}")
        return self.factory(config, **context)


@dataclass(frozen=True)
class PluginInfo:
    name: str
    version: str
    distribution: str
    components: tuple[tuple[str, str], ...] = field(default=())


@dataclass(frozen=True)
class Registry:
    """Immutable view of every component, by kind then name."""

    components: Mapping[str, Mapping[str, Component]]
    plugins: tuple[PluginInfo, ...]
    commands: Mapping[str, Any] = field(default_factory=dict)

    def names(self, kind: str) -> list[str]:
        return sorted(self.components.get(kind, {}))

    def get(self, kind: str, name: str) -> Component:
        """The component ``name`` of ``kind``; an unknown name raises with the valid ones."""
        table = self.components.get(kind)
        if table is None:
            raise ConfigError(f"unknown component kind '{kind}' (kinds: {', '.join(hookspecs.KINDS)})")
        try:
            return table[name]
        except KeyError:
            available = ", ".join(sorted(table)) or "none installed"
            raise UnknownComponentError(
                f"unknown {KIND_LABELS[kind]} '{name}' (available: {available})") from None

    def build(self, kind: str, name: str, config: Any = None, **context: Any) -> Any:
        if kind == "platform_motion":  # a motion may compose another one (a deck on a horizontal motion)
            context.setdefault("registry", self)
        return self.get(kind, name).build(config, **context)

    def require(self, kind: str, name: str, feature: str) -> Component:
        """The component, or a FeatureError naming the components of ``kind`` that have ``feature``."""
        comp = self.get(kind, name)
        if feature not in comp.features:
            have = sorted(n for n, c in self.components[kind].items() if feature in c.features)
            raise FeatureError(f"{KIND_LABELS[kind]} '{name}' has no {feature} model (available with {feature}: "
                               f"{', '.join(have) or 'none installed'})")
        return comp


def _plugin_manager() -> pluggy.PluginManager:
    pm = pluggy.PluginManager(hookspecs.PROJECT)
    pm.add_hookspecs(hookspecs)
    return pm


def build_registry(entry_points: bool = True, plugins: Iterable[ModuleType | object] = ()) -> Registry:
    """Create a plugin manager, load plugins, run every register hook once, freeze the result.

    Args:
        entry_points: load every module declared in the ``landing`` entry-point group (this is
            how in-tree and third-party plugins are found alike).
        plugins: extra plugin objects or modules to register (tests inject these).

    Raises:
        PluginError: a plugin fails to import, implements an unknown hook, or registers a
            name that another plugin registered already.
    """
    pm = _plugin_manager()
    dists: dict[str, tuple[str, str]] = {}
    if entry_points:
        for ep in importlib.metadata.entry_points(group=hookspecs.PROJECT):
            try:
                obj = ep.load()
            except Exception as exc:  # a broken third-party plugin must name itself
                raise PluginError(f"plugin entry point '{ep.name}' ({ep.value}) failed to load: "
                                  f"{exc}; reinstall or uninstall the package providing it") from exc
            if pm.is_registered(obj):
                continue
            dist = ep.dist
            name = getattr(obj, "__name__", ep.name)
            dists[name] = (dist.name if dist else "", dist.version if dist else "")
            pm.register(obj, name=name)
    for obj in plugins:
        if not pm.is_registered(obj):
            pm.register(obj, name=getattr(obj, "__name__", None))
    try:
        pm.check_pending()
    except pluggy.PluginValidationError as exc:
        raise PluginError(f"{exc}; hooks must be named landing_register_<kind> "
                          f"({', '.join(hookspecs.KINDS.values())})") from exc

    tables: dict[str, dict[str, Component]] = {kind: {} for kind in hookspecs.KINDS}
    owned: dict[str, list[tuple[str, str]]] = {}
    for kind, hook_name in hookspecs.KINDS.items():
        hook = getattr(pm.hook, hook_name)
        for impl in hook.get_hookimpls():
            plugin_name = pm.get_name(impl.plugin) or repr(impl.plugin)

            def register(name: str, config_type: type, factory: Callable[..., Any], *,
                         summary: str = "", features: Any = (), requires: Mapping[str, str] | None = None,
                         _kind: str = kind, _plugin: str = plugin_name) -> None:
                if not isinstance(name, str) or not name:
                    raise PluginError(f"plugin {_plugin} registered a {KIND_LABELS[_kind]} with "
                                      f"an empty or non-string name")
                if not (dataclasses.is_dataclass(config_type) and isinstance(config_type, type)):
                    raise PluginError(f"plugin {_plugin}: the config of {KIND_LABELS[_kind]} "
                                      f"'{name}' must be a dataclass type")
                if not callable(factory):
                    raise PluginError(f"plugin {_plugin}: the factory of {KIND_LABELS[_kind]} "
                                      f"'{name}' is not callable")
                table = tables[_kind]
                if name in table:
                    raise PluginError(f"{KIND_LABELS[_kind]} '{name}' is registered twice: by "
                                      f"{table[name].plugin} and by {_plugin}; uninstall one")
                if requires is not None and not (isinstance(requires, Mapping) and all(
                        isinstance(k, str) and k and isinstance(v, str) and v for k, v in requires.items())):
                    raise PluginError(f"plugin {_plugin}: requires of {KIND_LABELS[_kind]} '{name}' must map "
                                      f"module names to what installs them, e.g. {{'pybullet': 'landing[pybullet]'}}")
                table[name] = Component(_kind, name, config_type, factory, _plugin, summary, frozenset(features),
                                        tuple(sorted((requires or {}).items())))
                owned.setdefault(_plugin, []).append((_kind, name))

            impl.function(register=register)

    commands: dict[str, Any] = {}
    for impl in pm.hook.landing_register_commands.get_hookimpls():
        plugin_name = pm.get_name(impl.plugin) or repr(impl.plugin)

        def register_command(command: Any, _plugin: str = plugin_name) -> None:
            name = getattr(command, "name", None)
            if not name:
                raise PluginError(f"plugin {_plugin} registered a command without a name")
            if name in commands:
                raise PluginError(f"command '{name}' is registered twice: by {commands[name][0]} and by {_plugin}")
            commands[name] = (_plugin, command)

        impl.function(register=register_command)

    infos = []
    for name, plugin in pm.list_name_plugin():
        dist, version = dists.get(name, ("", ""))
        if not version:
            version = getattr(plugin, "__version__", "") or _own_version()
            dist = dist or "landing"
        infos.append(PluginInfo(name, version, dist, tuple(owned.get(name, ()))))
    frozen = MappingProxyType({k: MappingProxyType(v) for k, v in tables.items()})
    return Registry(frozen, tuple(sorted(infos, key=lambda i: i.name)),
                    MappingProxyType({k: v[1] for k, v in commands.items()}))


def _own_version() -> str:
    try:
        return importlib.metadata.version("landing")
    except importlib.metadata.PackageNotFoundError:
        return "0+unknown"
