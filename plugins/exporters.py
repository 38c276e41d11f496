"""Built-in exporters: ``.mcdf`` to and from texture files for engines and DCC tools.

Each format is a module of ``mcdf.formats`` (``spec/exports.md``): ``png-set`` and ``ktx2``
(folders of one file per texture of a layout, plus ``mcdf.json``) and ``exr`` (one OpenEXR
file of named channels). ``mcdf export`` / ``mcdf import`` and :func:`mcdf.export_image` /
:func:`mcdf.import_image` use them through the registry, like any third-party exporter.
"""

from __future__ import annotations

from mcdf import hookimpl
from mcdf.formats import ktx2, openexr, png_set


@hookimpl
def mcdf_register_stages(register):
    register("exporter", png_set.FORMAT, png_set.write_png_set,
             description="folder of PNG textures of a layout + mcdf.json (default layout: paper; packed "
                         "for a file with corner channels)",
             load=png_set.read_png_set, accept=png_set.accept, layouts=png_set.LAYOUTS,
             default_layout=png_set.DEFAULT_LAYOUT, default_layout_for=png_set.default_layout, suffix="")
    register("exporter", openexr.FORMAT, openexr.write_exr,
             description="one OpenEXR file: FLOAT fields, UINT indices, metadata in its header",
             load=openexr.read_exr, accept=openexr.accept, layouts=openexr.LAYOUTS,
             default_layout=openexr.DEFAULT_LAYOUT, suffix=openexr.SUFFIX)
    register("exporter", ktx2.FORMAT, ktx2.write_ktx2,
             description="folder of uncompressed KTX 2.0 textures of a layout + mcdf.json (default layout: separate)",
             load=ktx2.read_ktx2, accept=ktx2.accept, layouts=ktx2.LAYOUTS,
             default_layout=ktx2.DEFAULT_LAYOUT, suffix="")
