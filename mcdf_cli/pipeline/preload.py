"""What the pool's workers are forked from, imported once for all of them: importing this module is the preload.

The fork server (:func:`mcdf.pipeline.executors.pool_context`) imports the modules named by
:func:`mcdf.pipeline.executors.preload_modules`, this one first, and forks every worker from
that state; on Linux the ``mcdf`` command imports it itself, just before it forks the workers
from its own process (:func:`mcdf.pipeline.executors.prepare_pool`). Here it imports the item's code, the library API, mcdf's own stages (the ``mcdf``
entry points of the mcdf distribution, found here, in the server, so that the process that
starts it need not list the entry points first) and the modules an item imports only on first
use (the SVG sandbox, Pillow's decoders, the encoder's slot order and fit checks), which each
worker would otherwise import for its first item, and builds OpenCV's CIELAB tables (:func:`warm_up`).
Third-party plugins are imported by each worker, as it loads the registry, with the run's environment.

The server dies on any exception but ImportError in a preloaded module, and every worker with
it: nothing here may raise. A module that fails to import is left to the workers, which report
it as the item's error, naming the plugin.
"""

from __future__ import annotations

import importlib

#: Modules an item imports on first use, beyond those the item's and the stages' modules import.
ON_FIRST_USE = ("mcdf.sandbox", "subprocess", "mcdf.slots", "mcdf.fit", "numpy.ma", "fractions")


def built_in_modules() -> list[str]:
    """The modules of mcdf's own ``mcdf`` entry points, sorted."""
    from importlib.metadata import entry_points

    from mcdf.pluginmanager import DISTRIBUTION, ENTRY_POINT_GROUP, with_distributions

    return sorted({ep.module for (dist, _), ep in with_distributions(entry_points(group=ENTRY_POINT_GROUP))
                   if dist == DISTRIBUTION})


def preload() -> list[str]:
    """Import everything a worker needs; returns the modules that could not be imported."""
    failed = []
    try:
        names = ["mcdf.pipeline.item", "mcdf.api", *built_in_modules(), *ON_FIRST_USE]
    except Exception:  # no metadata: the workers find out for themselves
        names = ["mcdf.pipeline.item", "mcdf.api", *ON_FIRST_USE]
    for name in names:
        try:
            importlib.import_module(name)
        except Exception:
            failed.append(name)
    try:  # Pillow's common decoders (BMP, GIF, JPEG, PNG, PPM), which its first Image.open imports
        from PIL import Image

        Image.preinit()
    except Exception:
        failed.append("PIL.Image")
    try:
        warm_up()
    except Exception:
        failed.append("warm_up")
    return failed


def warm_up() -> None:
    """Pay once here what every worker's first item would: OpenCV's first RGB -> CIELAB conversion
    builds its tables (about 0.18 s of CPU; the flatten stage converts its palette).

    OpenCV is set to one thread first, as the workers are (:func:`mcdf.threads.pin_threads`): the
    server must hold no thread pool when it forks them, and with one thread OpenCV starts none.
    """
    import cv2
    import numpy as np

    cv2.setNumThreads(1)
    cv2.cvtColor(np.zeros((1, 2, 3), np.float32), cv2.COLOR_RGB2Lab)


FAILED = preload()
