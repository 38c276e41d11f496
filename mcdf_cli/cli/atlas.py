"""``mcdf atlas``: sprites (files, folders, globs, animated frames) into one sprite sheet (over :func:`mcdf.atlas.make_atlas`)."""

from __future__ import annotations

from pathlib import Path

import click

from mcdf.cli.common import CONTEXT, UserError, echo
from mcdf.options import ENCODE


@click.command(name="atlas", context_settings=CONTEXT)
@click.argument("inputs", nargs=-1, required=True)
@click.option("-o", "--output", required=True, type=click.Path(path_type=Path), help="The sheet, a .mcdf file.")
@click.option("--padding", type=click.IntRange(0, 1024), default=None,
              help="Texels around each frame that repeat its edge (room for bilinear taps and shadow offsets) "
                   "[default: the spread, rounded up].")
@click.option("--max-size", type=click.IntRange(1, 16384), default=4096, show_default=True,
              help="Largest side of the sheet, in texels.")
@ENCODE.click_options()
def atlas_command(inputs, output, padding, max_size, **settings):
    """Encode sprites and pack them into one sprite sheet (.mcdf with a frame table).

    Every input (files, folders, globs) is encoded at --size, as 'mcdf encode' would, and
    packed (MaxRects) into one set of fields with one LUT; every frame of an animated GIF,
    APNG or WebP is a frame NAME-0, NAME-1, ...

    \b
    Examples:
      mcdf atlas sprites/*.png -o sheet.mcdf --size 128
      mcdf atlas walk.gif icons/ -o sheet.mcdf --padding 6
      mcdf render sheet.mcdf --frame walk-3 -o walk-3.png --scale 4
    """
    from mcdf.cli.common import _identity

    if output.suffix.lower() != ".mcdf":
        raise UserError(f"{output}: the sheet must be a .mcdf file")
    import mcdf
    from mcdf.atlas import expand_inputs, make_atlas, sheet_stats
    from mcdf.errors import McdfError

    try:
        paths = expand_inputs(inputs)
    except McdfError as exc:
        raise UserError(str(exc)) from None
    target = _identity(output)
    for path in paths:
        if _identity(path) == target:
            raise UserError(f"{output}: the output would overwrite the input {path}")

    def progress(name, image):
        for warning in image.info.get("warnings", []):
            echo(f"mcdf: warning: {name}: {warning}", err=True)

    try:
        sheet = make_atlas(paths, padding=padding, max_size=max_size, progress=progress, **settings)
        mcdf.write_mcdf(sheet, output)
    except (McdfError, ValueError, OSError, MemoryError) as exc:
        text = str(exc) or type(exc).__name__
        named = any(str(path) in text for path in paths) or str(output) in text
        raise UserError(text if named else f"{output}: {text}") from None
    stats = sheet_stats(sheet)
    echo(f"{output}: {stats['frames']} frames in {sheet.width}x{sheet.height} texels ({stats['ratio']:.2f}x the "
         f"frames' {stats['frame_texels']}), {len(sheet.lut)} colours, padding {sheet.frame_padding}")
