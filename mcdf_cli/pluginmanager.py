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
from mcdf.stages import StageRegistry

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
    if autoload is None:
        autoload = not os.environ.get("MCDF_DISABLE_PLUGIN_AUTOLOAD")
    pm = pluggy.PluginManager("mcdf")
    pm.add_hookspecs(hookspecs)
    pm.mcdf_plugin_info = {}
    for name in blocked:
        pm.set_blocked(name)
    seen: dict[str, str] = {}
    for ep in sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda e: (e.dist.name if e.dist else "", e.name)):
        dist = ep.dist.name if ep.dist else None
        if not autoload and dist != DISTRIBUTION:
            continue
        if ep.name in seen:
            raise StageError(f'mcdf plugin "{ep.name}" is shipped by both {seen[ep.name]} and {dist}')
        seen[ep.name] = dist
        if pm.is_blocked(ep.name):
            continue
        try:
            plugin = ep.load()
        except Exception as exc:  # a broken third-party package must be named, not crash us
            raise StageError(f'error loading mcdf plugin "{ep.name}" from {dist}: {exc}') from exc
        pm.register(plugin, name=ep.name)
        pm.mcdf_plugin_info[ep.name] = PluginInfo(ep.name, dist, ep.dist.version if ep.dist else None, ep.value)
    pm.check_pending()
    if os.environ.get("MCDF_TRACE_PLUGINS"):
        pm.trace.root.setwriter(lambda message: sys.stderr.write(message))
        pm.enable_tracing()
    return pm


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
def default_registry() -> StageRegistry:
    """The registry of the installed plugins, built once per process on first use."""
    return build_registry(make_plugin_manager())
