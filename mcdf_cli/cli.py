"""The ``mcdf`` command line: a thin layer over :mod:`mcdf.api`.

Exit status: 0 on success, 1 when some items of a batch failed, 2 on bad input or usage.
Errors are one line on stderr, never a traceback.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click
import numpy as np
from PIL import Image

import mcdf
from mcdf import api, layouts
from mcdf.atomic import atomic_output
from mcdf.errors import McdfError
from mcdf.inspect import contact_sheet, describe, format_description
from mcdf.model import OUTLINE_METRICS
from mcdf.pipeline import parse_colour
from mcdf.plugins.sources import MAX_INPUT_PIXELS

CONTEXT = {"help_option_names": ["-h", "--help"], "max_content_width": 100}


class UserError(click.ClickException):
    """A one-line error with exit status 2."""

    exit_code = 2

    def show(self, file=None):
        click.echo(f"mcdf: error: {self.format_message()}", err=True)


def parse_effects(outline_colour: str | None, shadow: str | None, recolour) -> dict:
    """The ``render`` command's effect options as keywords of :func:`mcdf.render` (UserError when malformed)."""
    effects = {}
    try:
        if outline_colour is not None:
            effects["outline_colour"] = parse_colour(outline_colour) or (0, 0, 0, 0)
    except ValueError as exc:
        raise UserError(f"--outline-colour: {exc}") from None
    if shadow is not None:
        parts = shadow.split(",", 3)
        try:
            dx, dy, softness = (float(v) for v in parts[:3])
            if len(parts) != 4:
                raise ValueError
        except ValueError:
            raise UserError(f"--shadow: {shadow!r} is not DX,DY,SOFTNESS,COLOUR (for example 2,3,1.5,#00000080)") from None
        try:
            effects["shadow"] = (dx, dy, softness, parse_colour(parts[3]) or (0, 0, 0, 0))
        except ValueError as exc:
            raise UserError(f"--shadow: {exc}") from None
    palette = {}
    for item in recolour:
        old, sep, new = (part.strip() for part in item.partition("="))
        try:
            if not sep or not old:
                raise ValueError(f"{item!r} is not OLD=NEW (for example '#dc2828=#2850dc' or 3=white)")
            key = int(old) if old.isdigit() else "#%02x%02x%02x%02x" % (parse_colour(old) or (0, 0, 0, 0))
            palette[key] = parse_colour(new) or (0, 0, 0, 0)
        except ValueError as exc:
            raise UserError(f"--recolour: {exc}") from None
    if palette:
        effects["palette"] = palette
    return effects


def save_png(pixels: np.ndarray, path: Path) -> None:
    """Write an image atomically as PNG."""
    with atomic_output(path, suffix=".png") as tmp:
        Image.fromarray(pixels).save(tmp, format="PNG")


@click.group(context_settings=CONTEXT)
@click.version_option(mcdf.__version__, "-V", "--version", prog_name="mcdf")
def cli():
    """Multi-colour distance fields for sprites, icons and clip art.

    \b
    Quick start:
      mcdf encode sprite.svg -o sprite.mcdf        # RelSDF outline + RegSDF colours
      mcdf render sprite.mcdf -o big.png --scale 4 # crisp at any zoom
      mcdf inspect sprite.mcdf --channels sheet.png
    """


@cli.command(context_settings=CONTEXT)
@click.argument("inputs", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("-o", "--output", required=True, type=click.Path(path_type=Path),
              help="Output .mcdf file; a folder when several inputs are given.")
@click.option("--size", default=256, show_default=True, type=click.IntRange(1, api.MAX_FIELD_SIZE),
              help="Longest side of the fields, in texels.")
@click.option("--input-size", type=click.IntRange(1, 16384),
              help="Longest side SVG inputs are rasterised at [default: 2 x --size].")
@click.option("--outline-metric", type=click.Choice(OUTLINE_METRICS), default="relsdf", show_default=True,
              help="Metric of the outline channel; 'none' keeps dark strokes as colour regions.")
@click.option("--cutoff", type=click.FloatRange(0, 1),
              help="Default outline cutoff stored in the file [default: calibrated to the input's line area].")
@click.option("--spread", default=4.0, show_default=True, type=click.FloatRange(0.5, 64),
              help="Texels over which DF/SDF and region fields ramp.")
@click.option("--reach", default=2.0, show_default=True, type=click.FloatRange(0.5, 64),
              help="Texels within which regions of different colours get different IDs.")
@click.option("-b", "--relsdf-base", default=2.0, show_default=True, type=click.FloatRange(1, None, min_open=True),
              help="RelSDF base b (eq. 1-2).")
@click.option("-r", "--relsdf-rate", default=10.0, show_default=True, type=click.FloatRange(0, None, min_open=True),
              help="RelSDF rate r (eq. 1-2).")
@click.option("--bits", default="8", type=click.Choice(["8", "16"]), show_default=True, help="Field sample precision.")
@click.option("--merge-threshold", default=8.0, show_default=True, type=click.FloatRange(0, 200),
              help="Colours closer than this (CIELAB delta E) merge when flattening.")
@click.option("--line-colours", type=click.Choice(["dark", "thin"]), default="dark", show_default=True,
              help="Outline strokes: dark ones, or also thin, long strokes of any colour (each line "
                   "keeps its colour, from the LUT).")
@click.option("--max-pixels", type=click.IntRange(1, None), metavar="N",
              help="Refuse inputs (and SVG renders) of more pixels than this, before decoding them "
                   f"[default: {MAX_INPUT_PIXELS}].")
def encode(inputs, output, size, input_size, outline_metric, cutoff, spread, reach, relsdf_base, relsdf_rate,
           bits, merge_threshold, line_colours, max_pixels):
    """Encode images (PNG, JPEG, WebP, SVG, ...) into .mcdf files.

    \b
    Examples:
      mcdf encode cat.png -o cat.mcdf
      mcdf encode icon.svg -o icon.mcdf --size 128 --outline-metric sdf
      mcdf encode sprites/*.png -o fields/      # a batch; a bad file does not stop it
    """
    def work(path: Path, target: Path) -> str:
        rgba = api.load_image(path, target_size=input_size or 2 * size, max_pixels=max_pixels)
        image = api.encode(
            rgba, size=size, outline_metric=outline_metric, cutoff=cutoff, spread=spread, reach=reach,
            relsdf_base=relsdf_base, relsdf_rate=relsdf_rate, sample_bits=int(bits),
            flatten_options={"merge_threshold": merge_threshold},
            outline_options={"line_colours": line_colours} if line_colours != "dark" else None,
        )
        # A name that is not UTF-8 gets U+FFFD, not lone surrogates, which iNFO cannot hold.
        image.info["source"] = path.name.encode("utf-8", "surrogateescape").decode("utf-8", "replace")
        mcdf.write_mcdf(image, target)
        for warning in image.info.get("warnings", []):
            click.echo(f"mcdf: warning: {path}: {warning}", err=True)
        inks = f", {image.info['outline_colours']} outline colours" if "outline_colours" in image.info else ""
        return f"({image.width}x{image.height}, {len(image.lut)} colours{inks}, {image.info['regions']} regions)"

    run_batch(inputs, output, ".mcdf", work)


def run_batch(inputs, output: Path, suffix: str, work, *, is_target=None) -> None:
    """Run ``work(input, target)`` per input; one input's failure is reported and the rest go on.

    With several inputs (or an output ending in a slash, or an existing folder) ``output``
    is a folder and each target is ``output/STEM{suffix}``. ``is_target(folder)`` says an
    existing folder is itself an output to replace (an export folder), not a batch folder.
    Exit status 2 when the only input fails, 1 when some of several fail.
    """
    existing_folder = output.is_dir() and not (is_target and is_target(output))
    batch = len(inputs) > 1 or existing_folder or str(output).endswith(("/", "\\"))
    if batch and output.exists() and not output.is_dir():
        raise UserError(f"{output}: several inputs need an output folder")
    failed = 0
    for path in inputs:
        target = output / f"{path.stem}{suffix}" if batch else output
        try:
            note = work(path, target)
        except (McdfError, ValueError, OSError) as exc:
            message = str(exc) if str(path) in str(exc) else f"{path}: {exc}"
            if not batch:
                raise UserError(message) from None
            click.echo(f"mcdf: error: {message}", err=True)
            failed += 1
            continue
        click.echo(f"{path} -> {target} {note}")
    if failed:
        click.echo(f"mcdf: {failed} of {len(inputs)} inputs failed", err=True)
        sys.exit(1)


@cli.command(context_settings=CONTEXT)
@click.argument("sources", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("-o", "--output", required=True, type=click.Path(path_type=Path),
              help="Output PNG; a folder when several files are given.")
@click.option("--width", type=click.IntRange(1, 32768), help="Output width (height follows the aspect ratio).")
@click.option("--height", type=click.IntRange(1, 32768), help="Output height (width follows the aspect ratio).")
@click.option("--scale", type=click.FloatRange(0, 64, min_open=True), help="Output size relative to the source.")
@click.option("--cutoff", type=click.FloatRange(0, 1), help="Outline cutoff (higher: thinner) [default: the file's].")
@click.option("--background", default="transparent", show_default=True,
              help="Colour to composite over: a name, #rrggbb[aa], r,g,b[,a] or transparent.")
@click.option("--renderer", default="cpu", show_default=True,
              help="Renderer stage: cpu (numpy reference) or gl (the GLSL shader, headless through OSMesa).")
@click.option("--outline-colour", help="Draw the outline in this colour instead of the file's.")
@click.option("--shadow", metavar="DX,DY,SOFTNESS,COLOUR",
              help="Drop shadow under the sprite: offset and softness in texels (0,0,S,C: a glow).")
@click.option("--recolour", multiple=True, metavar="OLD=NEW",
              help="Swap a LUT colour (#rrggbb[aa] or a LUT index) for another; repeatable.")
@click.option("--layout", type=click.Choice(layouts.LAYOUTS),
              help="Draw from the textures of this layout (spec section 9.7); the image is the same.")
def render(sources, output, width, height, scale, cutoff, background, renderer, outline_colour, shadow, recolour,
           layout):
    """Render .mcdf files to PNG at any size.

    \b
    Examples:
      mcdf render cat.mcdf -o cat.png --width 1024
      mcdf render cat.mcdf -o thin.png --scale 4 --cutoff 0.65 --background white
      mcdf render fields/*.mcdf -o renders/ --scale 2
      mcdf render cat.mcdf -o fx.png --scale 4 --shadow 2,3,2,#00000080 --recolour '#dc2828=#2850dc'
      mcdf render cat.mcdf -o gpu.png --scale 4 --renderer gl
    """
    try:
        bg = parse_colour(background)
    except ValueError as exc:
        raise UserError(f"--background: {exc}") from None
    if scale is not None and (width or height):
        raise UserError("give --scale or --width/--height, not both")
    effects = parse_effects(outline_colour, shadow, recolour)

    def work(path: Path, target: Path) -> str:
        image = mcdf.read_mcdf(path)
        pixels = api.render(image, width=width, height=height, scale=scale, cutoff=cutoff, background=bg,
                            renderer=renderer, layout=layout, **effects)
        save_png(pixels, target)
        return f"({pixels.shape[1]}x{pixels.shape[0]})"

    run_batch(sources, output, ".png", work)


@cli.command(name="inspect", context_settings=CONTEXT)
@click.argument("source", type=click.Path(path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print JSON instead of text.")
@click.option("--channels", type=click.Path(path_type=Path), help="Write a contact sheet of every channel (PNG).")
def inspect_command(source, as_json, channels):
    """Show a .mcdf file's header, parameters, channels, LUT and problems.

    \b
    Examples:
      mcdf inspect cat.mcdf
      mcdf inspect cat.mcdf --json | jq .channels
      mcdf inspect cat.mcdf --channels cat-channels.png
    """
    try:
        image = mcdf.read_mcdf(source)
        facts = describe(image, file_bytes=source.stat().st_size, path=str(source))
        if channels is not None:
            preview = api.render(image, width=image.width * 2, background=(255, 255, 255, 255))
            save_png(contact_sheet(image, render=preview), channels)
    except (McdfError, ValueError, OSError) as exc:
        raise UserError(str(exc)) from None
    click.echo(json.dumps(facts, indent=2) if as_json else format_description(facts))
    if channels is not None and not as_json:
        click.echo(f"channels -> {channels}")


from mcdf import pipeline_cli  # noqa: E402  (the pipeline and plugins groups live in their own module)
cli.add_command(pipeline_cli.pipeline_group)
cli.add_command(pipeline_cli.plugins_group)
from mcdf.eval_cli import eval_command  # noqa: E402  (mcdf eval: the paper's Tables 1-3)
cli.add_command(eval_command)
from mcdf import export_cli  # noqa: E402  (mcdf export / mcdf import: textures for engines, spec/exports.md)
cli.add_command(export_cli.export_command)
cli.add_command(export_cli.import_command)


def main(argv=None):
    """Console entry point: load plugins' commands, then run."""
    from mcdf.pluginmanager import make_plugin_manager

    try:
        make_plugin_manager().hook.mcdf_register_commands(cli=cli)
    except McdfError as exc:
        click.echo(f"mcdf: error: {exc}", err=True)
        sys.exit(2)
    cli.main(args=argv, prog_name="mcdf")


if __name__ == "__main__":
    main()
