"""CPU vs GL renders and their amplified difference (docs/img/cpu-vs-gl.png), and the parity table.

    python benchmarks/gl_figure.py [--out docs/img/cpu-vs-gl.png] [--gain 128]

Top row: the dragon (OpenMoji 1F409, 256x256 fields) at 3x over white; bottom row: the
cactus (1F335, 192x192 fields) with effects (a recolour, an outline colour and a drop
shadow). Columns: the CPU reference renderer, the GL renderer (the GLSL shader through
OSMesa), and |CPU - GL| (largest channel) times ``--gain`` on black.

Then prints, for the cases the tests check (tests/plugins/test_render_gl.py), the mean
absolute difference per channel (the largest of the four) away from edges and at edges,
in 8-bit levels, and the share of pixels within the spec's D <= 1.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np
from PIL import Image, ImageDraw, ImageFont

import mcdf
from mcdf import testing
from mcdf.plugins.render_cpu import render_cpu
from mcdf.plugins.render_gl import get_context, render_gl

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples" / "openmoji"
WHITE = (255, 255, 255, 255)


def edges(reference: np.ndarray) -> np.ndarray:
    """Pixels whose 3x3 neighbourhood in ``reference`` varies in any channel."""
    kernel = np.ones((3, 3), np.uint8)
    varies = np.zeros(reference.shape[:2], bool)
    for c in range(4):
        varies |= cv2.dilate(reference[..., c], kernel) != cv2.erode(reference[..., c], kernel)
    return varies


def spec_d(r: np.ndarray, e: np.ndarray) -> np.ndarray:
    ra, ea = r[..., 3:4].astype(np.float64), e[..., 3:4].astype(np.float64)
    return np.maximum(np.abs(ra - ea)[..., 0], np.abs(r[..., :3] * ra - e[..., :3] * ea).max(axis=-1) / 255)


def encode_svg(name: str, size: int):
    return mcdf.encode(mcdf.load_image(EXAMPLES / f"{name}.svg", input_size=2 * size), size=size)


def figure(out: Path, gain: float) -> None:
    dragon, cactus = encode_svg("1F409", 256), encode_svg("1F335", 192)
    lut = ["#" + "".join(f"{c:02x}" for c in e) for e in cactus.lut.tolist()]
    green = max((c for c in lut if c[-2:] == "ff"), key=lambda c: int(c[3:5], 16) - int(c[1:3], 16))
    rows = [
        ("dragon, 256 fields, 3x", dragon, dict(width=768, height=768, background=WHITE)),
        ("cactus + effects", cactus, dict(width=768, height=768, background=WHITE, palette={green: "#3c64e6"},
                                          outline_colour=(90, 20, 120), shadow=(4, 5, 3, (0, 0, 0, 110)))),
    ]
    panel, label_h = 384, 28
    font = ImageFont.load_default(size=18)
    sheet = Image.new("RGB", (3 * panel, len(rows) * (panel + label_h)), "white")
    draw = ImageDraw.Draw(sheet)
    for r, (title, image, kwargs) in enumerate(rows):
        cpu, gl = render_cpu(image, **kwargs), render_gl(image, **kwargs)
        diff = np.abs(cpu.astype(np.int16) - gl.astype(np.int16)).max(axis=-1)
        amplified = np.clip(diff * gain, 0, 255).astype(np.uint8)
        tiles = [cpu[..., :3], gl[..., :3], np.repeat(amplified[..., None], 3, axis=-1)]
        names = [f"CPU: {title}", "GL (OSMesa)", f"|CPU - GL| x {gain:g} (max {diff.max()})"]
        y = r * (panel + label_h)
        for c, (tile, name) in enumerate(zip(tiles, names)):
            small = Image.fromarray(tile).resize((panel, panel), Image.LANCZOS if c < 2 else Image.BOX)
            if c == 2:  # keep single differing pixels visible after downsizing
                small = Image.fromarray(cv2.resize(tile, (panel, panel), interpolation=cv2.INTER_AREA))
                small = Image.fromarray(np.maximum(np.array(small), cv2.resize(
                    cv2.dilate(tile, np.ones((3, 3), np.uint8)), (panel, panel), interpolation=cv2.INTER_NEAREST)))
            sheet.paste(small, (c * panel, y + label_h))
            draw.text((c * panel + 8, y + 5), name, fill="black", font=font)
    out.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(out, optimize=True)
    print(f"wrote {out}")


def parity_table() -> None:
    images = {f"{n}@{s}": encode_svg(n, s) for n, s in (("1F409", 256), ("1F335", 192), ("1F604", 128))}
    images["smiley@64"] = mcdf.encode(testing.smiley(128), size=64)
    shapes = testing.draw(160, [testing.polygon([(10, 150), (80, 10), (150, 150)], testing.BLUE),
                                testing.disc(80, 100, 30, testing.GREEN),
                                testing.line((20, 20), (140, 60), 5, testing.BLACK)], background=WHITE)
    images["shapes-sdf-u16@80"] = mcdf.encode(shapes, size=80, outline_metric="sdf", bits=16)
    images["shapes-df@80"] = mcdf.encode(shapes, size=80, outline_metric="df")
    images["shapes-none@80"] = mcdf.encode(shapes, size=80, outline_metric="none")
    views = [("x4", 4.0, None, None), ("x2.7 c0.4 white", 2.7, 0.4, WHITE), ("x0.5 c0.62", 0.5, 0.62, None),
             ("333x97 white", (333, 97), None, WHITE)]
    effects = {"shadow": (3, 4, 2.5, (0, 0, 0, 128)), "glow": (0, 0, 3, "#ffcc00")}
    print("\n| file | view | away from edges | at edges | edge pixels | D <= 1 | max D |")
    print("|---|---|---|---|---|---|---|")
    for name, image in images.items():
        cases = [(v, z, cut, bg, {}) for v, z, cut, bg in views]
        cases += [(f"x3 {k}", 3.0, None, None, {"shadow": s}) for k, s in effects.items()]
        for view, zoom, cutoff, bg, fx in cases:
            w, h = zoom if isinstance(zoom, tuple) else (round(image.width * zoom), round(image.height * zoom))
            kwargs = dict(width=w, height=h, cutoff=cutoff, background=bg, **fx)
            cpu, gl = render_cpu(image, **kwargs), render_gl(image, **kwargs)
            at = edges(cpu)
            diff = np.abs(cpu.astype(np.int16) - gl.astype(np.int16)).astype(np.float64)
            d = spec_d(gl, cpu)
            print(f"| {name} | {view} | {diff[~at].mean(axis=0).max():.4f} | {diff[at].mean(axis=0).max():.4f} | "
                  f"{at.mean():.1%} | {(d <= 1).mean():.4%} | {d.max():.0f} |")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "img" / "cpu-vs-gl.png")
    parser.add_argument("--gain", type=float, default=128)
    parser.add_argument("--no-table", action="store_true")
    args = parser.parse_args(argv)
    context = get_context()
    print(f"GL: {context.renderer}, OpenGL {context.version}")
    figure(args.out, args.gain)
    if not args.no_table:
        parity_table()


if __name__ == "__main__":
    main()
