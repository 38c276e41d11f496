"""``mcdf export`` and ``mcdf import``: ``.mcdf`` files to and from texture files (``spec/exports.md``).

Both follow the command line's conventions (:mod:`mcdf.cli.common`): several inputs make a batch
into a folder (:func:`mcdf.cli.common.run_batch`), a bad input is one line ``mcdf: error: PATH:
PROBLEM`` and is skipped (exit status 1), a single bad input is exit status 2, and every
output is written atomically. ``--format`` offers every registered ``exporter`` stage, so a
plugin's format appears here by itself.
"""

from __future__ import annotations

from pathlib import Path

import click

from mcdf.cli.common import CONTEXT, UserError, run_batch
from mcdf.errors import McdfError

#: The sidecar file that marks a folder as an export (``mcdf.formats.sidecar.SIDECAR_NAME``; a test keeps them equal).
SIDECAR_NAME = "mcdf.json"


class ExporterChoice(click.Choice):
    """The registered exporters' names, looked up when first needed (so plugins' formats appear)."""

    def __init__(self):
        super().__init__((), case_sensitive=True)

    @property
    def choices(self):
        from mcdf.pluginmanager import default_registry

        try:
            return tuple(default_registry().names("exporter"))
        except McdfError as exc:
            raise UserError(str(exc)) from None

    @choices.setter
    def choices(self, value):  # click.Choice.__init__ assigns; the registry is the source
        pass


def _is_export_folder(folder: Path) -> bool:
    """An existing export (it holds an ``mcdf.json``): one target to replace, not a batch folder."""
    return (folder / SIDECAR_NAME).is_file()


@click.command(name="export", context_settings=CONTEXT)
@click.argument("inputs", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("--format", "fmt", required=True, type=ExporterChoice(),
              help="png-set: a folder of PNGs + mcdf.json; exr: one OpenEXR file; ktx2: a folder of "
                   "KTX 2.0 textures + mcdf.json (and any format a plugin adds).")
@click.option("--layout", metavar="LAYOUT",
              help="Texture layout (spec/mcdf-v1.md#layouts): separate, paper or packed "
                   "[default: paper for png-set (packed, or separate, for a file with corner channels), "
                   "separate for ktx2; exr has none].")
@click.option("-o", "--output", required=True, type=click.Path(path_type=Path),
              help="Output folder (png-set, ktx2) or .exr file; with several inputs, a folder that gets "
                   "one STEM folder or STEM.exr per input.")
def export_command(inputs, fmt, layout, output):
    """Export .mcdf files as textures for engines and DCC tools, exactly (mcdf import reads them back).

    \b
    Examples:
      mcdf export cat.mcdf --format png-set -o cat-textures   # the paper's three RGBA8 PNGs
      mcdf export cat.mcdf --format png-set --layout packed -o cat-packed
      mcdf export cat.mcdf --format exr -o cat.exr             # FLOAT fields, UINT indices
      mcdf export cat.mcdf --format ktx2 -o cat-ktx2           # KTX 2.0, layout separate
      mcdf export fields/*.mcdf --format ktx2 -o textures/     # a batch: textures/STEM/ each
    """
    import mcdf
    from mcdf.export import check_layout_option, export_image, exporter

    try:
        stage = exporter(fmt)
        check_layout_option(stage, layout)
    except McdfError as exc:
        raise UserError(f"--layout: {exc}" if layout is not None else str(exc)) from None
    default_for = stage.attributes.get("default_layout_for")  # a default that depends on the file

    def work(path: Path, target: Path) -> str:
        image = mcdf.read_mcdf(path)
        chosen = layout or (default_for(image) if default_for else stage.attributes.get("default_layout"))
        export_image(image, target, format=fmt, layout=chosen)
        corners = ", corner channels" if image.corners is not None else ""
        return f"({fmt}{', layout ' + chosen if chosen else ''}{corners})"

    run_batch(inputs, output, stage.attributes.get("suffix", ""), work, is_target=_is_export_folder)


@click.command(name="import", context_settings=CONTEXT)
@click.argument("inputs", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("-o", "--output", required=True, type=click.Path(path_type=Path),
              help="Output .mcdf file; a folder when several inputs are given.")
def import_command(inputs, output):
    """Read exports (PNG set folders, .exr files, KTX2 folders) back into .mcdf files, exactly.

    The format of each input is recognised by its contents.

    \b
    Examples:
      mcdf import cat-textures -o cat.mcdf
      mcdf import cat.exr -o cat.mcdf
      mcdf import textures/* -o fields/      # a batch; a bad input does not stop it
    """
    import mcdf
    from mcdf.export import import_image

    def work(path: Path, target: Path) -> str:
        image = import_image(path)
        mcdf.write_mcdf(image, target)
        return f"({image.width}x{image.height}, {len(image.lut)} colours)"

    run_batch(inputs, output, ".mcdf", work)
