"""``mcdf encode``: images to ``.mcdf`` files (a thin layer over :func:`mcdf.encode`)."""

from __future__ import annotations

from pathlib import Path

import click

from mcdf.cli.common import CONTEXT, Frame, StageProgress, echo, run_batch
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
    from mcdf.errors import McdfError

    items: list = []
    for path in inputs:  # every frame of an animated GIF, APNG or WebP is an item: NAME-0, NAME-1, ...
        try:
            frames = mcdf.input_frames(path)
        except McdfError:  # an unsupported or unreadable file: its own item reports it
            frames = [(None, path.stem)]
        items += [path] if frames[0][0] is None else [Frame(path, k, name) for k, name in frames]

    def work(item, target: Path) -> str:
        path, frame = (item.path, item.index) if isinstance(item, Frame) else (item, None)
        progress = StageProgress(str(item))
        try:
            image = mcdf.encode_file(path, frame=frame, progress=progress, **settings)
        finally:
            progress.done()
        mcdf.write_mcdf(image, target)
        for warning in image.info.get("warnings", []):
            echo(f"mcdf: warning: {path}: {warning}", err=True)
        inks = f", {image.info['outline_colours']} outline colours" if "outline_colours" in image.info else ""
        return f"({image.width}x{image.height}, {len(image.lut)} colours{inks}, {image.info['regions']} regions)"

    run_batch(items, output, ".mcdf", work)
