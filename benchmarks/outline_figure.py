"""docs/img/outline-colours.png: outlines of three colours, each drawn in its own LUT colour.

A synthetic 256x256 sprite (a yellow disc in a brown ring, an orange box in a dark red frame,
a black line), encoded at 128 with ``line_colours="thin"`` and rendered at 512.

    python benchmarks/outline_figure.py [--renderer cpu|gl]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from PIL import Image

import mcdf
from mcdf import testing

ROOT = Path(__file__).resolve().parent.parent
BROWN, DARK_RED, ORANGE = (70, 35, 10, 255), (150, 0, 0, 255), (250, 150, 40, 255)


def sprite():
    box = [(150, 60), (235, 60), (235, 200), (150, 200)]
    return testing.draw(256, [testing.disc(80, 128, 55, testing.YELLOW), testing.disc(80, 128, 55, BROWN, thickness=5),
                              testing.polygon(box, ORANGE)]
                        + [testing.line(p, q, 5, DARK_RED) for p, q in zip(box, box[1:] + box[:1])]
                        + [testing.line((20, 240), (240, 240), 4, testing.BLACK)], background=testing.WHITE)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--renderer", default="gl")
    args = parser.parse_args(argv)
    image = mcdf.encode(sprite(), size=128, outline_options={"line_colours": "thin"})
    inks = [tuple(int(c) for c in image.lut[i]) for i in image.outline_colours()]
    print(f"{len(image.lut)} LUT entries, outline colours {inks}")
    out = ROOT / "docs" / "img" / "outline-colours.png"
    Image.fromarray(mcdf.render(image, width=512, renderer=args.renderer)).save(out)
    print(f"-> {out}")


if __name__ == "__main__":
    main()
