"""mcdf: multi-colour distance fields for cartoon sprites, icons and clip art.

Library API (the CLI is a thin layer over these)::

    import mcdf
    rgba = mcdf.load_image("sprite.svg", input_size=512)
    image = mcdf.encode(rgba, size=256)           # -> McdfImage
    mcdf.write_mcdf(image, "sprite.mcdf")
    pixels = mcdf.render(mcdf.read_mcdf("sprite.mcdf"), width=1024)

The names are imported on first use, so that ``import mcdf`` (and ``mcdf --version``) does
not load numpy, OpenCV or the plugins.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

#: Where each public name lives.
_EXPORTS = {
    "hookimpl": "mcdf._markers",
    "encode": "mcdf.api",
    "encode_file": "mcdf.api",
    "load_image": "mcdf.api",
    "input_frames": "mcdf.api",
    "render": "mcdf.api",
    "stage": "mcdf.api",
    "read_mcdf": "mcdf.formats.mcdf_container",
    "write_mcdf": "mcdf.formats.mcdf_container",
    "export_image": "mcdf.export",
    "import_image": "mcdf.export",
    "make_atlas": "mcdf.atlas",
    "McdfImage": "mcdf.model",
    "Frame": "mcdf.model",
    "RenderParameters": "mcdf.model",
    "McdfError": "mcdf.errors",
    "McdfFormatError": "mcdf.errors",
    "InputImageError": "mcdf.errors",
    "StageError": "mcdf.errors",
}

__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'mcdf' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # once: later lookups are plain attribute reads
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
