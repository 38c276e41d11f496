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
    raise McdfFormatError(_not_read_reason(path, names))


def _not_read_reason(path: Path, names: list[str]) -> str:
    """Why no exporter read ``path``: what is wrong with its ``mcdf.json``, or what it is."""
    import stat

    from mcdf.formats.sidecar import SIDECAR_NAME, read_sidecar_json

    formats = ", ".join(names) or "none"
    try:
        mode = path.stat().st_mode
    except OSError as exc:
        return f"{path}: cannot read ({exc.strerror or exc})"
    if stat.S_ISDIR(mode):
        sidecar = path / SIDECAR_NAME
        if not os.path.lexists(sidecar):
            return f"{path}: a folder without {SIDECAR_NAME}, so not an export folder (formats: {formats})"
        obj = read_sidecar_json(path)  # raises the one-line reason when it cannot be read or parsed
        value = obj.get("format") if isinstance(obj, dict) else None
        if not isinstance(obj, dict):
            return f"{sidecar}: must be a JSON object, got {type(obj).__name__}"
        if value is None:
            return f"{sidecar}: has no \"format\" key naming the export's format (formats: {formats})"
        shown = repr(value) if isinstance(value, str) else json_text(value)
        return f"{sidecar}: format {shown} is not one any exporter reads (formats: {formats})"
    if not stat.S_ISREG(mode):
        return f"{path}: not a regular file or a folder"
    return f"{path}: not a file or folder any exporter reads (formats: {formats})"


def json_text(value) -> str:
    """``value`` as short JSON, for a message."""
    import json

    text = json.dumps(value, ensure_ascii=False)
    return text if len(text) <= 40 else text[:37] + "..."
