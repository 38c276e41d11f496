"""``mcdf encode``: images to ``.mcdf`` files (a thin layer over :func:`mcdf.encode`)."""

from __future__ import annotations

from pathlib import Path

import click

from mcdf.cli.common import CONTEXT, echo, run_batch
from mcdf.options import ENCODE


@click.command(name="encode", context_settings=CONTEXT)
@click.argument("inputs", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("-o", "--output", required=True, type=click.Path(path_type=Path),
              help="Output .mcdf file; a folder when several inputs are given.")
@ENCODE.click_options()
def encode_command(inputs, output, **settings):
    """Encode images (PNG, JPEG, WebP, SVG, ...) into .mcdf files.

    \b
    Examples:
      mcdf encode cat.png -o cat.mcdf
      mcdf encode icon.svg -o icon.mcdf --size 128 --outline-metric sdf
      mcdf encode sprites/*.png -o fields/      # a batch; a bad file does not stop it
    """
    import mcdf

    def work(path: Path, target: Path) -> str:
        image = mcdf.encode_file(path, **settings)
        mcdf.write_mcdf(image, target)
        for warning in image.info.get("warnings", []):
            echo(f"mcdf: warning: {path}: {warning}", err=True)
        inks = f", {image.info['outline_colours']} outline colours" if "outline_colours" in image.info else ""
        return f"({image.width}x{image.height}, {len(image.lut)} colours{inks}, {image.info['regions']} regions)"

    run_batch(inputs, output, ".mcdf", work)
