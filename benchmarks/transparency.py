"""Semi-transparent flat colours: sprites with ``opacity`` / ``fill-opacity`` over black and white.

Protocol (as ``benchmarks/quality.py``): each SVG, written here, is rasterised at 512 (the
input), encoded at 256 and rendered at 1024; the 512 raster magnified bilinearly is the
baseline; both are compared with the SVG rasterised at 1024, composited over black and over
white (over black, a colour whose alpha was lost shows most).

    python benchmarks/transparency.py
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

#: The test sprites: (name, SVG). Edges are antialiased by resvg.
SPRITES = {
    "disc40": """<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 100">
  <circle cx="50" cy="50" r="38" fill="#dc2828" fill-opacity=".4"/>
</svg>""",
    "butterfly": """<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 100">
  <g opacity=".5"><ellipse cx="30" cy="40" rx="24" ry="30" fill="#2850dc"/>
  <ellipse cx="70" cy="40" rx="24" ry="30" fill="#2850dc"/></g>
  <ellipse cx="50" cy="55" rx="9" ry="34" fill="#6a3d1e"/>
  <g fill="#f0c020" opacity=".5"><circle cx="28" cy="75" r="14"/><circle cx="72" cy="75" r="14"/></g>
</svg>""",
    "glass": """<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 100">
  <rect x="14" y="10" width="72" height="80" rx="10" fill="#3cb44b" fill-opacity=".7"/>
  <circle cx="50" cy="40" r="20" fill="#ffffff" fill-opacity=".25"/>
  <rect x="30" y="62" width="40" height="14" fill="#dc2828"/>
</svg>""",
}


def composite(rgba: np.ndarray, background) -> np.ndarray:
    a = rgba[..., 3:4].astype(np.float32) / 255
    bg = np.array(background, np.float32)
    return (rgba[..., :3].astype(np.float32) * a + bg * (1 - a) + 0.5).astype(np.uint8)


def magnify(rgba: np.ndarray, size: int) -> np.ndarray:
    """Bilinear magnification of premultiplied colour, as a GPU samples a premultiplied texture."""
    a = rgba[..., 3:4].astype(np.float32) / 255
    pm = np.concatenate([rgba[..., :3] * a, a * 255], axis=2)
    big = cv2.resize(pm, (size, size), interpolation=cv2.INTER_LINEAR)
    cover = big[..., 3:4]
    rgb = np.where(cover > 0, big[..., :3] * 255 / np.maximum(cover, 1e-6), 0)
    return np.clip(np.concatenate([rgb, cover], axis=2) + 0.5, 0, 255).astype(np.uint8)


def evaluate(path: Path, field_size: int = 256, input_size: int = 512, view: int = 1024, **encode_options) -> dict:
    """PSNR of mcdf and of the magnified raster against the SVG at ``view``, over black and over white."""
    import mcdf
    from mcdf.plugins.quality_metrics import psnr

    truth = mcdf.load_image(path, input_size=view)
    source = mcdf.load_image(path, input_size=input_size)
    t0 = time.perf_counter()
    image = mcdf.encode(source, size=field_size, **encode_options)
    seconds = time.perf_counter() - t0
    ours = mcdf.render(image, width=view)
    raster = magnify(source, view)
    row = {"image": path.stem, "encode_s": seconds, "lut": image.lut.tolist()}
    for name, background in (("black", (0, 0, 0)), ("white", (255, 255, 255))):
        reference = composite(truth, background)
        row[name] = {"mcdf": psnr(reference, composite(ours, background)),
                     f"raster {input_size}": psnr(reference, composite(raster, background))}
    return row


def main(argv=None, **encode_options) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--field-size", type=int, default=256)
    parser.add_argument("--lut", action="store_true", help="print each image's LUT")
    args = parser.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for name, text in SPRITES.items():
            path = Path(folder) / f"{name}.svg"
            path.write_text(text)
            rows.append(evaluate(path, args.field_size, **encode_options))
    print(f"fields {args.field_size} from the SVG at 512, rendered at 1024; PSNR (dB) against the SVG at 1024\n")
    print("| sprite | mcdf over black | raster 512 over black | mcdf over white | raster 512 over white | encode s |")
    print("|---|---|---|---|---|---|")
    for row in rows:
        b, w = row["black"], row["white"]
        print(f"| {row['image']} | {b['mcdf']:.2f} | {b['raster 512']:.2f} | {w['mcdf']:.2f} | {w['raster 512']:.2f} "
              f"| {row['encode_s']:.2f} |")
        if args.lut:
            print("    LUT", ["#" + "".join(f"{c:02x}" for c in e) for e in row["lut"]])
    gaps = [row["black"]["mcdf"] - row["black"]["raster 512"] for row in rows]
    print(f"\nmcdf - raster over black: min {min(gaps):+.2f} dB, mean {statistics.fmean(gaps):+.2f} dB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
