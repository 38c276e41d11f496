"""``mcdf view``: a ``.mcdf`` file as one self-contained WebGL2 page (over :func:`mcdf.webgl.view_page`)."""

from __future__ import annotations

from pathlib import Path

import click

from mcdf.cli.common import CONTEXT, UserError, echo


@click.command(name="view", context_settings=CONTEXT)
@click.argument("source", type=click.Path(path_type=Path))
@click.option("-o", "--output", type=click.Path(path_type=Path), default=None,
              help="Write the page here (.html); without it, open it in the browser.")
@click.option("--width", type=click.IntRange(1, 16384), default=None, help="Canvas width [default: the window's].")
@click.option("--height", type=click.IntRange(1, 16384), default=None, help="Canvas height [default: the window's].")
@click.option("--background", default="transparent", show_default=True,
              help="What the file is drawn over at load: a name, #rrggbb[aa], r,g,b[,a] or transparent.")
def view_command(source, output, width, height, background):
    """Look at a .mcdf file in the browser: one HTML page, drawn with WebGL2.

    The page holds everything (textures as data: URIs, the script inlined; nothing from the
    network). It draws the file fitted to the window; move the pointer for the controls:
    pan (drag), zoom (wheel), cutoff, outline colour, palette swaps, shadow/glow,
    background, and the frame of a sprite sheet.

    \b
    Examples:
      mcdf view sprite.mcdf                       # opens it in the browser
      mcdf view sheet.mcdf -o sheet.html --background white
    """
    import mcdf
    from mcdf.colours import parse_colour
    from mcdf.errors import McdfError
    from mcdf.webgl import view_page

    try:
        bg = parse_colour(background)
    except ValueError as exc:
        raise UserError(f"--background: {exc}") from None
    if output is not None and output.suffix.lower() not in (".html", ".htm"):
        raise UserError(f"{output}: the page must be an .html file")
    try:
        image = mcdf.read_mcdf(source)
        page = view_page(image, width=width, height=height, background=bg, title=source.name)
    except (McdfError, ValueError, OSError) as exc:
        text = str(exc)
        raise UserError(text if str(source) in text else f"{source}: {text}") from None
    if output is None:
        import tempfile
        import webbrowser

        folder = Path(tempfile.mkdtemp(prefix="mcdf-view-"))
        output = folder / (source.stem + ".html")
    from mcdf.atomic import atomic_write_bytes

    atomic_write_bytes(output, page.encode("utf-8"))
    echo(f"{source} -> {output} ({len(page)} bytes)")
    if output.parent.name.startswith("mcdf-view-"):
        webbrowser.open(output.resolve().as_uri())
