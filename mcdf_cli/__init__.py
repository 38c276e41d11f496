"""mcdf: multi-colour distance fields for cartoon sprites, icons and clip art.

Library API (the CLI is a thin layer over these)::

    import mcdf
    rgba = mcdf.load_image("sprite.svg", target_size=512)
    image = mcdf.encode(rgba, size=256)           # -> McdfImage
    mcdf.write_mcdf(image, "sprite.mcdf")
    pixels = mcdf.render(mcdf.read_mcdf("sprite.mcdf"), width=1024)
"""

import pluggy

__version__ = "0.1.0"

#: Marker for plugin hook implementations: ``@mcdf.hookimpl``.
hookimpl = pluggy.HookimplMarker("mcdf")

from mcdf.errors import InputImageError, McdfError, McdfFormatError, StageError  # noqa: E402
from mcdf.model import McdfImage, RenderParameters  # noqa: E402
from mcdf.formats.mcdf_container import read_mcdf, write_mcdf  # noqa: E402
from mcdf.api import encode, load_image, render  # noqa: E402
from mcdf.export import export_image, import_image  # noqa: E402

__all__ = [
    "__version__",
    "hookimpl",
    "encode",
    "load_image",
    "render",
    "read_mcdf",
    "write_mcdf",
    "export_image",
    "import_image",
    "McdfImage",
    "RenderParameters",
    "McdfError",
    "McdfFormatError",
    "InputImageError",
    "StageError",
]
