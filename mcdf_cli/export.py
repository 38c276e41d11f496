"""Export an :class:`~mcdf.model.McdfImage` to texture files and import it back, exactly.

The formats are ``exporter`` stages (``mcdf.plugins.exporters`` registers ``png-set``,
``exr`` and ``ktx2``; ``spec/exports.md`` defines them), so a plugin's format works here and
in ``mcdf export`` / ``mcdf import`` like a built-in one::

    mcdf.export_image(image, "sprite-textures", format="png-set")   # a folder: the paper layout
    mcdf.export_image(image, "sprite.exr", format="exr")
    again = mcdf.import_image("sprite-textures")                    # the same channels, LUT, params
"""

from __future__ import annotations

import os
from pathlib import Path

from mcdf.errors import McdfError, McdfFormatError
from mcdf.model import McdfImage
from mcdf.pluginmanager import default_registry
from mcdf.stages import Stage, StageRegistry

KIND = "exporter"


def exporter(format: str, registry: StageRegistry | None = None) -> Stage:
    """The exporter stage ``format``; StageError (an McdfError) listing the choices if there is none."""
    return (registry or default_registry()).get(KIND, format)


def check_layout_option(stage: Stage, layout: str | None) -> None:
    """McdfError unless ``layout`` is None or one of the layouts the exporter writes."""
    if layout is None:
        return
    choices = tuple(stage.attributes.get("layouts", ()))
    if not choices:
        raise McdfError(f"the {stage.name} format has no texture layouts (got layout {layout!r})")
    if layout not in choices:
        raise McdfError(f"the {stage.name} format writes layout {', '.join(choices)}, not {layout!r}")


def export_image(image: McdfImage, path: str | os.PathLike, *, format: str, layout: str | None = None,
                 registry: StageRegistry | None = None) -> None:
    """Write ``image`` to ``path`` in ``format`` (and texture ``layout``, default the format's own).

    Raises
    ------
    McdfError
        No such format, a layout the format does not have, an image the layout cannot hold
        exactly (the one-line reason), or a ``path`` that exists and is not the format's
        output (an export folder is replaced only if it holds nothing but an export).
    """
    stage = exporter(format, registry)
    check_layout_option(stage, layout)
    stage(image, path, layout=layout)


def import_image(path: str | os.PathLike, *, registry: StageRegistry | None = None) -> McdfImage:
    """Read an export of any registered format: the first exporter whose ``accept`` says yes reads it.

    Raises
    ------
    McdfFormatError
        Nothing at ``path``, no format recognises it, or the format's reader finds a problem
        (the message names the file).
    """
    registry = registry or default_registry()
    path = Path(path)
    if not path.exists():
        raise McdfFormatError(f"{path}: no such file or folder")
    names = registry.names(KIND)
    for name in names:
        stage = registry.get(KIND, name)
        accept, load = stage.attributes.get("accept"), stage.attributes.get("load")
        if accept is None or load is None:
            continue
        try:
            accepted = bool(accept(path))
        except Exception:  # a sniffing function must not take import down; the others may still know the file
            accepted = False
        if accepted:
            return load(path)
    raise McdfFormatError(f"{path}: not a file or folder any exporter reads (formats: {', '.join(names) or 'none'})")
