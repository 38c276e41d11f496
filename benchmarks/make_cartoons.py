"""Generated cartoon SVGs: art of other styles than the shared emoji, to check that a change generalises.

    python benchmarks/make_cartoons.py OUTDIR [--per-style 4] [--seed 0]

Writes ``STYLE-NN.svg`` files (72-unit view box, like OpenMoji) of random overlapping shapes
(discs, rounded boxes, polygons, stars, ellipses) and thin lines, in six styles that the
shared OpenMoji have little of:

- ``flat``: fills only, no outline (flat icon sets);
- ``black-stroke``: black strokes of 0.6-2 units, round or mitred joins (stickers, clip art);
- ``colour-stroke``: strokes of a dark brown, navy or purple (not dark enough to be outline);
- ``night``: a dark background (#101018, #202a36) behind black-stroked or unstroked shapes
  (game sprites drawn over a dark screen);
- ``cel``: discs with a shade 8-26 levels darker clipped inside them (cel shading), with and
  without strokes;
- ``glass``: some fills at 40-80 % opacity over others (overlays, highlights).

The same seed gives the same files. Evaluate them with the quality and artefact benchmarks::

    python benchmarks/make_cartoons.py /tmp/cartoons
    python benchmarks/quality.py --data /tmp/cartoons --per-image
    python benchmarks/artefacts.py --data /tmp/cartoons --zooms 2,8 --per-image
"""

from __future__ import annotations

import argparse
import math
import random
from pathlib import Path

PALETTE = ("#e63946", "#f1faee", "#a8dadc", "#457b9d", "#1d3557", "#ffb703", "#fb8500", "#8ecae6", "#219ebc",
           "#2a9d8f", "#e9c46a", "#f4a261", "#264653", "#6a4c93", "#ff595e", "#8ac926", "#1982c4", "#ffca3a",
           "#c0c0c0", "#ffffff")
CEL_BASES = ((255, 204, 170), (120, 180, 90), (90, 140, 220), (240, 180, 60), (200, 90, 90), (180, 180, 190))
STYLES = ("flat", "black-stroke", "colour-stroke", "night", "cel", "glass")


def _polygon(cx: float, cy: float, r: float, corners: int, turn: float, spike: float = 0.0) -> str:
    """Points of a regular polygon, or of a star when ``spike`` (0-1) pulls every other point in."""
    n = corners * (2 if spike else 1)
    points = []
    for i in range(n):
        angle = turn + 2 * math.pi * i / n
        radius = r * (1 - spike) if spike and i % 2 else r
        points.append(f"{cx + radius * math.cos(angle):.1f},{cy + radius * math.sin(angle):.1f}")
    return " ".join(points)


def _shape(rng: random.Random, stroke: str | None, opacity: bool) -> str:
    colour = rng.choice(PALETTE)
    cx, cy, r = rng.uniform(14, 58), rng.uniform(14, 58), rng.uniform(5, 20)
    paint = f'fill="{colour}"'
    if opacity and rng.random() < 0.4:
        paint += f' fill-opacity="{rng.choice((0.4, 0.6, 0.8))}"'
    if stroke:
        paint += (f' stroke="{stroke}" stroke-width="{rng.choice((0.6, 1, 1.5, 2))}"'
                  f' stroke-linejoin="{rng.choice(("round", "miter"))}"')
    kind = rng.randrange(5)
    if kind == 0:
        return f'<circle cx="{cx:.1f}" cy="{cy:.1f}" r="{r:.1f}" {paint}/>'
    if kind == 1:
        return (f'<rect x="{cx - r:.1f}" y="{cy - 0.6 * r:.1f}" width="{2 * r:.1f}" height="{1.2 * r:.1f}" '
                f'rx="{rng.uniform(0, r / 2):.1f}" {paint}/>')
    if kind == 2:
        return f'<polygon points="{_polygon(cx, cy, r, rng.randrange(3, 8), rng.uniform(0, 6))}" {paint}/>'
    if kind == 3:
        points = _polygon(cx, cy, r, rng.randrange(4, 9), rng.uniform(0, 6), rng.uniform(0.3, 0.6))
        return f'<polygon points="{points}" {paint}/>'
    return (f'<ellipse cx="{cx:.1f}" cy="{cy:.1f}" rx="{r:.1f}" ry="{r * rng.uniform(0.3, 0.9):.1f}" '
            f'transform="rotate({rng.uniform(0, 180):.0f} {cx:.1f} {cy:.1f})" {paint}/>')


def _lines(rng: random.Random) -> list[str]:
    lines = []
    for _ in range(rng.randrange(0, 4)):
        x1, y1, x2, y2 = (rng.uniform(8, 64) for _ in range(4))
        lines.append(f'<line x1="{x1:.1f}" y1="{y1:.1f}" x2="{x2:.1f}" y2="{y2:.1f}" stroke="{rng.choice(PALETTE)}" '
                     f'stroke-width="{rng.choice((0.25, 0.4, 0.7, 1.2))}" stroke-linecap="round"/>')
    return lines


def _cel(rng: random.Random) -> list[str]:
    stroke = ' stroke="#000" stroke-width="1.5"' if rng.random() < 0.5 else ""
    body = []
    for k in range(rng.randrange(2, 5)):
        base = rng.choice(CEL_BASES)
        shade = tuple(max(0, v - rng.choice((8, 12, 16, 20, 26))) for v in base)
        cx, cy, r = rng.uniform(18, 54), rng.uniform(18, 54), rng.uniform(8, 18)
        body.append(f'<circle cx="{cx:.1f}" cy="{cy:.1f}" r="{r:.1f}" fill="rgb{base}"{stroke}/>')
        body.append(f'<clipPath id="shade{k}"><circle cx="{cx:.1f}" cy="{cy:.1f}" r="{r - 0.8:.1f}"/></clipPath>'
                    f'<circle clip-path="url(#shade{k})" cx="{cx + 0.45 * r:.1f}" cy="{cy + 0.35 * r:.1f}" '
                    f'r="{0.8 * r:.1f}" fill="rgb{shade}"/>')
    return body


def cartoon(style: str, rng: random.Random) -> str:
    """One SVG document of ``style`` (see the module docstring)."""
    if style == "cel":
        body = _cel(rng)
    else:
        body = []
        stroke = {"flat": None, "black-stroke": "#000", "glass": None,
                  "colour-stroke": rng.choice(("#3d2b1f", "#1d3557", "#6a4c93")),
                  "night": rng.choice((None, "#000"))}[style]
        if style == "night":
            body.append(f'<rect width="72" height="72" fill="{rng.choice(("#101018", "#202a36"))}"/>')
        body += [_shape(rng, stroke, opacity=style == "glass") for _ in range(rng.randrange(4, 9))]
        body += _lines(rng)
    return f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 72 72" width="72" height="72">{"".join(body)}</svg>\n'


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--per-style", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for s, style in enumerate(STYLES):
        for i in range(args.per_style):
            rng = random.Random(args.seed * 1_000_003 + s * 1000 + i)
            (args.out / f"{style}-{i:02d}.svg").write_text(cartoon(style, rng))
    print(f"{len(STYLES) * args.per_style} SVGs in {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
