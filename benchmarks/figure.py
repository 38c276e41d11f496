"""The README picture: the 512 input magnified, the mcdf render, and the vector ground truth.

    python benchmarks/figure.py [-o docs/img/input-vs-render.png]

Each row is one bundled example; the left half shows the whole sprite, the right a
4x zoom of a detail, where raster blur and distance-field crispness differ most.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np
from PIL import Image, ImageDraw

import mcdf
from mcdf.testing import over_white

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = [("1F604", (1120, 520)), ("1F409", (900, 560)), ("1F6D1", (900, 900))]
TILE = 320


def row(svg: Path, crop_at: tuple[int, int]) -> list[np.ndarray]:
    source = mcdf.load_image(svg, input_size=512)
    image = mcdf.encode(source, size=256)
    view = 2048
    truth = over_white(mcdf.load_image(svg, input_size=view))
    raster = cv2.resize(over_white(source).astype(np.float32), (view, view), interpolation=cv2.INTER_LINEAR)
    raster = raster.round().astype(np.uint8)
    ours = mcdf.render(image, width=view, background=(255, 255, 255, 255))[..., :3]
    y, x = crop_at
    zoom = lambda a: cv2.resize(a[y : y + 256, x : x + 256], (TILE, TILE), interpolation=cv2.INTER_NEAREST)  # noqa
    whole = lambda a: cv2.resize(a, (TILE, TILE), interpolation=cv2.INTER_AREA)  # noqa
    return [whole(ours), zoom(raster), zoom(ours), zoom(truth)]


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("-o", "--output", type=Path, default=ROOT / "docs" / "img" / "input-vs-render.png")
    args = parser.parse_args(argv)
    labels = ["mcdf render (256 fields)", "512 raster, 8x zoom", "mcdf, 8x zoom", "SVG, 8x zoom"]
    rows = [row(ROOT / "examples" / "openmoji" / f"{name}.svg", at) for name, at in EXAMPLES]
    gap, head = 6, 22
    sheet = Image.new("RGB", (4 * TILE + 3 * gap, head + len(rows) * (TILE + gap)), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    for c, label in enumerate(labels):
        draw.text((c * (TILE + gap) + 6, 5), label, fill=(0, 0, 0))
    for r, tiles in enumerate(rows):
        for c, tile in enumerate(tiles):
            sheet.paste(Image.fromarray(tile), (c * (TILE + gap), head + r * (TILE + gap)))
    args.output.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(args.output)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
