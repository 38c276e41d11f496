"""Sprite-sheet packing: sheet texels against the frames' texels, and GPU bytes against separate sets.

Usage::

    python benchmarks/atlas.py [--size 256] [--padding P] [FOLDER]

Encodes every SVG of FOLDER (default ``../shared/data/openmoji/color``) at ``--size``,
packs them with ``mcdf.make_atlas`` and prints the sheet's size, its texels over the frames'
texels (the packing overhead, padding included), the number of colours of the merged LUT, and
for each texture layout the GPU bytes of the sheet against the sum over the sprites as
separate texture sets (the reference measured in the same run).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import mcdf
from mcdf import layouts
from mcdf.atlas import make_atlas, sheet_stats

ROOT = Path(__file__).resolve().parents[1]


def gpu_bytes(image, layout: str) -> int | None:
    if layouts.unsupported_reason(image, layout) is not None:
        return None
    return layouts.layout_bytes(layout, image.width, image.height, len(image.lut),
                                has_outline=image.outline is not None,
                                field_bits=8 * image.region_fields.dtype.itemsize)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", nargs="?", default=str(ROOT.parent / "shared" / "data" / "openmoji" / "color"))
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--padding", type=int, default=None)
    args = parser.parse_args(argv)
    paths = sorted(Path(args.folder).glob("*.svg"))
    if not paths:
        print(f"no SVGs in {args.folder}", file=sys.stderr)
        return 2
    started = time.perf_counter()
    alone = [mcdf.encode_file(p, size=args.size) for p in paths]
    encoded = time.perf_counter()
    sheet = make_atlas(list(zip([p.stem for p in paths], alone)), padding=args.padding)
    packed = time.perf_counter()
    stats = sheet_stats(sheet)
    print(f"{len(paths)} sprites at --size {args.size}: encoded in {encoded - started:.1f} s, "
          f"packed in {packed - encoded:.2f} s")
    print(f"sheet {sheet.width}x{sheet.height} = {stats['sheet_texels']} texels, frames {stats['frame_texels']} "
          f"texels: {stats['ratio']:.3f}x (padding {sheet.frame_padding}); LUT {len(sheet.lut)} colours "
          f"(largest single LUT {max(len(a.lut) for a in alone)})")
    print("| layout | sheet GPU bytes | separate sets, sum | ratio | texture sets to bind |")
    print("|---|---|---|---|---|")
    for layout in layouts.LAYOUTS:
        one = gpu_bytes(sheet, layout)
        each = [gpu_bytes(a, layout) for a in alone]
        total = None if None in each else sum(each)
        ratio = f"{one / total:.3f}" if one and total else "-"
        shown = lambda v: f"{v:,}" if v is not None else "does not fit"  # noqa: E731
        print(f"| {layout} | {shown(one)} | {shown(total)} | {ratio} | 1 vs {len(alone)} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
