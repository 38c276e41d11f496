"""Loading plugins: built-in and third-party stages alike come from the ``mcdf`` entry-point group.

Environment switches:

``MCDF_DISABLE_PLUGIN_AUTOLOAD=1``
    load only the entry points of the ``mcdf`` distribution itself.
``MCDF_TRACE_PLUGINS=1``
    print every hook call with its arguments and results to stderr.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from functools import lru_cache
from importlib.metadata import entry_points

import pluggy

from mcdf import hookspecs
from mcdf.errors import StageError
from mcdf.stages import StageRegistry  # noqa: E402

ENTRY_POINT_GROUP = "mcdf"
DISTRIBUTION = "mcdf"


@dataclass(frozen=True)
class PluginInfo:
    name: str
    distribution: str | None
    version: str | None
    module: str


def make_plugin_manager(*, autoload: bool | None = None, blocked: tuple[str, ...] = ()) -> pluggy.PluginManager:
    """A fresh plugin manager with every ``mcdf`` entry point registered.

    Most code wants the process's own, :func:`plugin_manager`; this one is for tests and
    tools that need a manager of their own (other ``blocked`` names, say).

    Parameters
    ----------
    autoload : bool, optional
        Load third-party entry points too. Defaults to True unless
        ``MCDF_DISABLE_PLUGIN_AUTOLOAD`` is set.
    blocked : tuple of str
        Entry-point names not to load.

    Raises
    ------
    StageError
        Two distributions ship an entry point of the same name, or one fails to import.
    """
    pm = _new_manager(blocked)
    _load_entry_points(pm, autoload=autoload, builtin=True, third_party=True)
    return pm


def _new_manager(blocked: tuple[str, ...] = ()) -> pluggy.PluginManager:
    pm = pluggy.PluginManager("mcdf")
    pm.add_hookspecs(hookspecs)
    pm.mcdf_plugin_info = {}
    for name in blocked:
        pm.set_blocked(name)
    if os.environ.get("MCDF_TRACE_PLUGINS"):
        pm.trace.root.setwriter(lambda message: sys.stderr.write(message))
        pm.enable_tracing()
    return pm


def _load_entry_points(pm: pluggy.PluginManager, *, autoload: bool | None, builtin: bool, third_party: bool) -> None:
    """Register the entry points of mcdf's own distribution (``builtin``) and of others (``third_party``).

    Entry points already registered are left alone, so a manager can be filled in two steps.
    Name clashes are checked over all of them every time (listing entry points is cheap;
    importing them is not).
    """
    if autoload is None:
        autoload = not os.environ.get("MCDF_DISABLE_PLUGIN_AUTOLOAD")
    seen: dict[str, str] = {}
    found = with_distributions(entry_points(group=ENTRY_POINT_GROUP))
    for (dist, version), ep in sorted(found, key=lambda pair: (pair[0][0] or "", pair[1].name)):
        ours = dist == DISTRIBUTION
        if not autoload and not ours:
            continue
        if ep.name in seen:
            raise StageError(f'mcdf plugin "{ep.name}" is shipped by both {seen[ep.name]} and {dist}')
        seen[ep.name] = dist
        if pm.is_blocked(ep.name) or pm.has_plugin(ep.name) or not (builtin if ours else third_party):
            continue
        try:
            plugin = ep.load()
        except Exception as exc:  # a broken third-party package must be named, not crash us
            raise StageError(f'error loading mcdf plugin "{ep.name}" from {dist}: {exc}') from exc
        pm.register(plugin, name=ep.name)
        pm.mcdf_plugin_info[ep.name] = PluginInfo(ep.name, dist, version, ep.value)
    pm.check_pending()


def with_distributions(eps) -> list[tuple[tuple[str | None, str | None], object]]:
    """Each entry point of ``eps`` as ``((distribution name, version), entry point)``, (None, None) if unknown.

    Each distribution's METADATA is read once: every ``Distribution.name`` or ``.version``
    parses the whole file (mcdf's holds the README, 29 kB), which came to 44 parses for the
    built-ins' 11 entry points, about 60 ms of CPU in every process that loads the plugins.
    """
    known: dict[int, tuple[str | None, str | None]] = {}
    out = []
    for ep in eps:
        dist = ep.dist
        if dist is None:
            out.append(((None, None), ep))
            continue
        if id(dist) not in known:  # eps keeps every dist alive: ids are not reused meanwhile
            metadata = dist.metadata
            known[id(dist)] = (metadata["Name"], metadata["Version"])
        out.append((known[id(dist)], ep))
    return out


def build_registry(pm: pluggy.PluginManager) -> StageRegistry:
    """Call every plugin's ``mcdf_register_stages`` and collect the stages."""
    registry = StageRegistry()
    for impl in pm.hook.mcdf_register_stages.get_hookimpls():
        name = pm.get_name(impl.plugin) or repr(impl.plugin)
        try:
            impl.function(**{arg: registry.register_from(name) for arg in impl.argnames if arg == "register"})
        except StageError:
            raise
        except Exception as exc:
            raise StageError(f"plugin {name!r} failed in mcdf_register_stages: {exc}") from exc
    return registry


@lru_cache(maxsize=1)
def _process_manager() -> pluggy.PluginManager:
    return _new_manager()


def plugin_manager() -> pluggy.PluginManager:
    """The process's one plugin manager, every entry point loaded (once, on first use)."""
    pm = _process_manager()
    if not getattr(pm, "mcdf_complete", False):
        _load_entry_points(pm, autoload=None, builtin=True, third_party=True)
        pm.mcdf_complete = True
    return pm


def command_plugin_manager() -> pluggy.PluginManager:
    """The process's plugin manager with at least the third-party plugins loaded.

    mcdf's own plugins register stages, never commands, and importing them loads numpy and
    OpenCV; ``mcdf --help`` needs only the plugins that may add commands.
    """
    pm = _process_manager()
    if not getattr(pm, "mcdf_complete", False):
        _load_entry_points(pm, autoload=None, builtin=False, third_party=True)
    return pm


@lru_cache(maxsize=1)
def default_registry() -> StageRegistry:
    """The registry of the installed plugins, built once per process on first use."""
    return build_registry(plugin_manager())


def plugin_infos() -> dict[str, PluginInfo]:
    """Entry-point name -> :class:`PluginInfo` (distribution, version) of the installed plugins."""
    try:
        return dict(plugin_manager().mcdf_plugin_info)
    except StageError:
        return {}
