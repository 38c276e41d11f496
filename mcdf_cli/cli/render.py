"""``mcdf render``: ``.mcdf`` files to PNG, JPEG or WebP at any size (over :func:`mcdf.render`)."""

from __future__ import annotations

from pathlib import Path

import click

from mcdf.cli.common import CONTEXT, UserError, parse_effects, run_batch
from mcdf.options import RENDER


@click.command(name="render", context_settings=CONTEXT)
@click.argument("sources", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("-o", "--output", required=True, type=click.Path(path_type=Path),
              help="Output image (.png, .jpg, .webp); a folder of PNGs when several files are given.")
@RENDER.click_options("width", "height", "scale")
@click.option("--stretch", is_flag=True, help="With --width and --height both: fill them exactly, "
                                             "not keeping the aspect ratio (by default the image fits inside).")
@RENDER.click_options("cutoff", "background", "renderer", "outline_colour", "shadow")
@click.option("--recolour", multiple=True, metavar="OLD=NEW",
              help="Swap a LUT colour (#rrggbb[aa] or a LUT index) for another; repeatable.")
@RENDER.click_options("layout")
@click.option("--frame", metavar="NAME", default=None,
              help="Draw this frame of a sprite sheet (mcdf atlas) as the sprite alone looks; sizes are the frame's.")
def render_command(sources, output, width, height, scale, stretch, cutoff, background, renderer, outline_colour,
                   shadow, recolour, layout, frame):
    """Render .mcdf files at any size.

    \b
    Examples:
      mcdf render cat.mcdf -o cat.png --width 1024
      mcdf render cat.mcdf -o thin.png --scale 4 --cutoff 0.65 --background white
      mcdf render fields/*.mcdf -o renders/ --scale 2
      mcdf render cat.mcdf -o fx.png --scale 4 --shadow 2,3,2,#00000080 --recolour '#dc2828=#2850dc'
      mcdf render cat.mcdf -o gpu.png --scale 4 --renderer gl
      mcdf render sheet.mcdf --frame walk-3 -o walk-3.png --scale 4
    """
    from mcdf.colours import parse_colour
    from mcdf.images import image_format

    try:
        bg = parse_colour(background)
    except ValueError as exc:
        raise UserError(f"--background: {exc}") from None
    if scale is not None and (width or height):
        raise UserError("give --scale or --width/--height, not both")
    if stretch and not (width and height):
        raise UserError("--stretch needs both --width and --height")
    effects = parse_effects(outline_colour, shadow, recolour)
    if len(sources) == 1 and not output.is_dir() and not str(output).endswith("/"):
        try:
            image_format(output)
        except ValueError as exc:
            raise UserError(str(exc)) from None

    def work(path: Path, target: Path) -> str:
        import mcdf
        from mcdf.geometry import fit_inside
        from mcdf.images import save_image

        image = mcdf.read_mcdf(path)
        if frame is not None:
            from mcdf.atlas import frame_image

            image = frame_image(image, frame)
        w, h = (width, height) if stretch or not (width and height) else fit_inside(image, width, height)
        pixels = mcdf.render(image, width=w, height=h, scale=scale, cutoff=cutoff, background=bg,
                             renderer=renderer, layout=layout, **effects)
        save_image(pixels, target)
        return f"({pixels.shape[1]}x{pixels.shape[0]})"

    run_batch(sources, output, ".png", work)
