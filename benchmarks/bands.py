"""Thin bands: a light or dark band 1-3 px wide (at 512) between two flat colours, through the PNG path.

Synthetic art (no public art set): a disc of radius 180 (viewBox 512) split by a band of width
``w`` pixels at an angle, colour A on one side and B on the other, with or without a black
outline, plus lines that must stay colours of their own. Each SVG is rasterised at 512, saved as
a PNG and encoded as ``mcdf encode`` does (``mcdf.encode_file``, 256 fields), then rendered at 2x
(512) and 8x (2048; two windows of 384 px, the band's middle and its end at the rim) the fields over white
and over black and compared with the SVG rasterised at that size (cut to the window): PSNR over
the whole render or windows and near the band (pixels within 2 input pixels of the
band's vector shape). Printed per image: the flat colour count (against the art's), and the four
near-band and whole-image PSNRs; then per design the means and the worst.

    python benchmarks/bands.py [--designs gap,dark] [--widths 1.2,1.8,2.6] [--angles 0,15,45] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np
from PIL import Image

#: design: (colour A, colour B, band colour, black outline, colours the art has, transparent included)
DESIGNS = {
    "gap": ("#e53935", "#1e88e5", "#ffffff", False),           # a white gap between red and blue
    "gap-outline": ("#e53935", "#1e88e5", "#ffffff", True),    # ... inside a black outline
    "split": ("#43a047", "#43a047", "#ffffff", True),          # a white cut through one green shape
    "pale": ("#6d4c41", "#3949ab", "#fff59d", False),          # a pale yellow band between brown and indigo
    "grey-white": ("#bdbdbd", "#1e88e5", "#ffffff", True),     # white beside light grey (17 delta E)
    "dark": ("#ffd54f", "#81d4fa", "#212121", False),          # a dark band between yellow and light blue
    "dark-outline": ("#ffcc80", "#ffcc80", "#3e2723", True),   # a dark brown line in one fill
    "mid": ("#1a237e", "#ffffff", "#8c91be", False),           # a line the colour of A and B's mix
}
RADIUS, CENTRE, OUTLINE = 180.0, 256.0, 10.0
WINDOW = 384  # at 8x: the side of each window (pixels)
BACKGROUNDS = {"white": (255, 255, 255), "black": (0, 0, 0)}


def band_polygon(width: float, angle: float, offset: float = 0.3, half_length: float = 400.0) -> list:
    """Corners of the band: ``width`` px wide, through the centre shifted ``offset`` px, ``angle`` degrees from vertical."""
    t = math.radians(angle)
    dx, dy = math.sin(t), -math.cos(t)  # along the band
    nx, ny = math.cos(t), math.sin(t)  # across it
    cx, cy = CENTRE + offset * nx, CENTRE + offset * ny
    h = width / 2
    return [(cx + s * half_length * dx + u * h * nx, cy + s * half_length * dy + u * h * ny)
            for s, u in ((-1, -1), (1, -1), (1, 1), (-1, 1))]


def svg_text(design: str, width: float, angle: float, band_only: bool = False) -> str:
    """The SVG of one design (``band_only``: the band alone in black, clipped as drawn: the near-band mask)."""
    a, b, band, outline = DESIGNS[design]
    corners = band_polygon(width, angle)
    points = " ".join(f"{x:.4f},{y:.4f}" for x, y in corners)
    # B: the half-plane on the band's right, as a large polygon, clipped to the disc
    half = band_polygon(1000.0, angle, offset=0.3 + 500.0)
    half_points = " ".join(f"{x:.4f},{y:.4f}" for x, y in half)
    inner = RADIUS - (OUTLINE / 2 if outline else 0)
    clip = (f'<defs><clipPath id="c"><circle cx="{CENTRE}" cy="{CENTRE}" r="{inner}"/></clipPath></defs>')
    if band_only:
        body = f'<g clip-path="url(#c)"><polygon points="{points}" fill="#000"/></g>'
    else:
        body = (f'<g clip-path="url(#c)"><circle cx="{CENTRE}" cy="{CENTRE}" r="{RADIUS}" fill="{a}"/>'
                f'<polygon points="{half_points}" fill="{b}"/><polygon points="{points}" fill="{band}"/></g>')
        if outline:
            body += (f'<circle cx="{CENTRE}" cy="{CENTRE}" r="{RADIUS - OUTLINE / 2}" fill="none" stroke="#000" '
                     f'stroke-width="{OUTLINE}"/>')
    return f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 512 512" width="512" height="512">{clip}{body}</svg>'


def art_colours(design: str) -> int:
    """Palette entries the art has: its distinct fills, the outline, transparency."""
    a, b, band, outline = DESIGNS[design]
    return len({a, b, band} | ({"#000000"} if outline else set())) + 1


def composite(rgba: np.ndarray, bg) -> np.ndarray:
    a = rgba[..., 3:4].astype(np.float32) / 255
    return (rgba[..., :3].astype(np.float32) * a + np.float32(bg) * (1 - a) + 0.5).astype(np.uint8)


def psnr_of(squared_errors: np.ndarray) -> float:
    """PSNR (dB) of squared errors (levels); an exact render scores 100."""
    mse = float(squared_errors.mean())
    return 100.0 if mse == 0 else 10 * math.log10(255.0**2 / mse)


def window_svg(text: str, size: int, box) -> bytes:
    """``text`` (viewBox 0 0 512 512) cut to pixels ``box = (x, y, side)`` of its rasterisation at ``size``."""
    unit = 512 / size
    x, y, side = box
    cut = f'viewBox="{x * unit:.6f} {y * unit:.6f} {side * unit:.6f} {side * unit:.6f}" width="{side}" height="{side}"'
    return text.replace('viewBox="0 0 512 512" width="512" height="512"', cut).encode()


def evaluate(design: str, width: float, angle: float, folder: Path, zooms=(2, 8)) -> dict:
    """One image's numbers: at 2x the whole render, at 8x two windows of :data:`WINDOW` (the band's middle and
    where it meets the disc's rim), each against the SVG cut to the window."""
    import mcdf
    from mcdf.evaluation.metrics import render_region
    from mcdf.plugins.sources import load_svg

    stem = f"{design}-w{width:g}-a{angle:g}"
    png = folder / f"{stem}.png"
    text, band_text = svg_text(design, width, angle), svg_text(design, width, angle, band_only=True)
    svg = folder / f"{stem}.svg"
    svg.write_text(text)
    Image.fromarray(mcdf.load_image(svg, input_size=512)).save(png)
    image = mcdf.encode_file(png)
    row = {"image": stem, "design": design, "colours": len(image.lut), "art": art_colours(design)}
    t = math.radians(angle)
    for zoom in zooms:
        size = zoom * 256
        if zoom <= 2:
            boxes = [(0, 0, size)]
        else:
            s = size / 512
            centres = [(CENTRE, CENTRE), (CENTRE + 150 * math.sin(t), CENTRE - 150 * math.cos(t))]
            boxes = [(int(cx * s) - WINDOW // 2, int(cy * s) - WINDOW // 2, WINDOW) for cx, cy in centres]
        reach = max(1, round(2 * size / 512))
        for bg_name, bg in BACKGROUNDS.items():
            err_all, err_band = [], []
            for box in boxes:
                truth = load_svg(svg, target_size=box[2], data=window_svg(text, size, box))
                band = load_svg(svg, target_size=box[2], data=window_svg(band_text, size, box))[..., 3] > 0
                near = cv2.dilate(band.view(np.uint8), np.ones((2 * reach + 1, 2 * reach + 1), np.uint8)) > 0
                x, y, side = box
                test = render_region(image, size, size, (x, y, side, side), background=(*bg, 255))[..., :3]
                err = (composite(truth, bg).astype(np.float64) - test) ** 2
                err_all.append(err.reshape(-1, 3))
                err_band.append(err[near])
            row[f"{zoom}x {bg_name}"] = {"band": psnr_of(np.concatenate(err_band)),
                                         "all": psnr_of(np.concatenate(err_all))}
    return row


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--designs", default=",".join(DESIGNS))
    parser.add_argument("--widths", default="1.2,1.8,2.6")
    parser.add_argument("--angles", default="0,15,45")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args(argv)
    designs = [d for d in args.designs.split(",") if d]
    widths = [float(w) for w in args.widths.split(",")]
    angles = [float(a) for a in args.angles.split(",")]
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for design in designs:
            for width in widths:
                for angle in angles:
                    rows.append(evaluate(design, width, angle, Path(folder)))
    keys = [k for k in rows[0] if "x " in k]
    print("| image | colours (art) | " + " | ".join(f"{k} band / all" for k in keys) + " |")
    print("|---|---|" + "---|" * len(keys))
    for r in rows:
        cells = " | ".join(f"{r[k]['band']:.2f} / {r[k]['all']:.2f}" for k in keys)
        print(f"| {r['image']} | {r['colours']} ({r['art']}) | {cells} |")
    print()
    print("| design | colours right | " + " | ".join(f"{k} band mean (worst) / all mean" for k in keys) + " |")
    print("|---|---|" + "---|" * len(keys))
    for design in designs + ["all"]:
        mine = [r for r in rows if design in ("all", r["design"])]
        cells = " | ".join(f"{statistics.fmean(r[k]['band'] for r in mine):.2f} ({min(r[k]['band'] for r in mine):.2f})"
                           f" / {statistics.fmean(r[k]['all'] for r in mine):.2f}" for k in keys)
        right = sum(r["colours"] == r["art"] for r in mine)
        print(f"| {design} | {right}/{len(mine)} | {cells} |")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
