"""``mcdf inspect``: a ``.mcdf`` file's facts (named so as not to shadow the standard library's ``inspect``)."""

from __future__ import annotations

import json
from pathlib import Path

import click

from mcdf.cli.common import CONTEXT, UserError, echo


@click.command(name="inspect", context_settings=CONTEXT)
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
    import mcdf
    from mcdf.cli.common import batch_targets
    from mcdf.describe import contact_sheet, describe, format_description
    from mcdf.errors import McdfError
    from mcdf.images import save_image

    if channels is not None:
        batch_targets([source], channels, ".png")  # never over the file being inspected
    try:
        image = mcdf.read_mcdf(source)
        facts = describe(image, file_bytes=source.stat().st_size, path=str(source))
        if channels is not None:
            preview = mcdf.render(image, width=image.width * 2, background=(255, 255, 255, 255))
            save_image(contact_sheet(image, render=preview), channels)
    except (McdfError, ValueError, OSError, MemoryError) as exc:
        raise UserError(str(exc) or type(exc).__name__) from None
    echo(json.dumps(facts, indent=2) if as_json else format_description(facts))
    if channels is not None and not as_json:
        echo(f"channels -> {channels}")
