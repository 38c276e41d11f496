"""The hook implementation marker, ``@mcdf.hookimpl``, that plugins put on their hook functions."""

import pluggy

#: Marker for plugin hook implementations: ``@mcdf.hookimpl``.
hookimpl = pluggy.HookimplMarker("mcdf")
