"""Corner benchmark (issue 14): how sharp corners come out at 8x, with and without corner channels.

Protocol: each SVG rasterised at 512 is the input, encoded at 256 (the default encoder, then
with ``corners="polygon"``, spec ``#chunk-crnr``); renders at 2048 (8x of the fields) and at
512 (2x) are composited over white and over black and compared with the SVG rasterised at
that size. Per image:

- **corner discs**: mean absolute error (levels, RGB) over the pixels within 8 px (at 2048) of
  a true vertex: the polygon vertices of the SVG's shapes, and for stroked shapes also the
  outer corners of the stroke (miter joins), read from the SVG (polygon elements only);
- **overall**: PSNR (dB) and mean absolute error of the whole render at 2x and at 8x;
- the same for the 512 input raster magnified bilinearly (at 2x it is the truth itself);
- encode and render times (CPU seconds of the worker, ``time.process_time``; ratios in the same run).

The polygon SVGs (stars, arrows, chevrons, with and without black strokes) and the curved ones
(a leaf, a crescent, a flame, a pie slice, a leaf over a square: tips where curved sides meet,
or a curved side meets a straight one; their tips listed in a ``data-vertices`` attribute) and
the stroked cartoon-style ones (``cusps-stroke``, ``spikes-stroke``, ``crown-stroke``: fills under
round-joined black strokes, whose visible corners are where curved and straight sides meet; their
discs found as OpenMoji's, below) are written by ``--make-svgs`` to ``benchmarks/data/corners/``
(deterministic; committed). OpenMoji images
(``--data``) have no polygon vertices in their SVGs: their corner discs are found on the truth
at 2048 by OpenCV (``cv2.goodFeaturesToTrack``, corners of the alpha and colour edges).

    python benchmarks/corners.py [--data DIR]... [--images a,b] [--jobs 1] [--make-svgs] [--crops DIR [--picture PNG] [--at S:x,y;...]]
"""

from __future__ import annotations

import argparse
import math
import re
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import cv2
import numpy as np

from mcdf.threads import pin_threads

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "benchmarks" / "data" / "corners"
FIELD_SIZE, INPUT_SIZE, ZOOM, DISC = 256, 512, 8, 8
BACKGROUNDS = {"white": (255, 255, 255), "black": (0, 0, 0)}


# --------------------------------------------------------------------------- the SVGs

def star(cx, cy, r_out, r_in, points, turn=-90.0):
    out = []
    for k in range(2 * points):
        r = r_out if k % 2 == 0 else r_in
        a = math.radians(turn + 180.0 * k / points)
        out.append((cx + r * math.cos(a), cy + r * math.sin(a)))
    return out


def arrow(x0, y0, length, shaft, head, head_len, angle=0.0):
    pts = [(0, -shaft / 2), (length - head_len, -shaft / 2), (length - head_len, -head / 2), (length, 0),
           (length - head_len, head / 2), (length - head_len, shaft / 2), (0, shaft / 2)]
    c, s = math.cos(math.radians(angle)), math.sin(math.radians(angle))
    return [(x0 + x * c - y * s, y0 + x * s + y * c) for x, y in pts]


def chevron(cx, cy, width, height, thick):
    return [(cx - width / 2, cy - height / 2), (cx, cy + height / 2 - thick), (cx + width / 2, cy - height / 2),
            (cx + width / 2, cy - height / 2 + thick), (cx, cy + height / 2), (cx - width / 2, cy - height / 2 + thick)]


def polygon_svg(shapes, stroke: float = 0.0) -> str:
    """An SVG of 512 x 512 user units with ``shapes`` = [(colour, points)], drawn in order."""
    body = []
    for colour, points in shapes:
        pts = " ".join(f"{x:.3f},{y:.3f}" for x, y in points)
        extra = (f' stroke="#000000" stroke-width="{stroke:g}" stroke-linejoin="miter" stroke-miterlimit="10"'
                 if stroke else "")
        body.append(f'<polygon points="{pts}" fill="{colour}"{extra}/>')
    return ('<svg xmlns="http://www.w3.org/2000/svg" width="512" height="512" viewBox="0 0 512 512">\n'
            + "\n".join(body) + "\n</svg>\n")


def _arc_end(cx, cy, r, degrees):
    a = math.radians(degrees)
    return cx + r * math.cos(a), cy + r * math.sin(a)


def curved_svg(shapes) -> str:
    """An SVG of 512 x 512 user units with ``shapes`` = [(colour, path data, tips)], drawn in order."""
    body = []
    for colour, d, tips in shapes:
        listed = " ".join(f"{x:.3f},{y:.3f}" for x, y in tips)
        body.append(f'<path d="{d}" fill="{colour}" data-vertices="{listed}"/>')
    return ('<svg xmlns="http://www.w3.org/2000/svg" width="512" height="512" viewBox="0 0 512 512">\n'
            + "\n".join(body) + "\n</svg>\n")


def curved_set() -> dict[str, str]:
    """Tips of curved sides: what polygon corners do not cover (issue 14's leaf tips, flames, moons)."""
    def leaf(x1, y1, x2, y2, r):  # two circular arcs of radius r through both tips
        return f"M {x1:.3f} {y1:.3f} A {r} {r} 0 0 1 {x2:.3f} {y2:.3f} A {r} {r} 0 0 1 {x1:.3f} {y1:.3f} Z", \
            [(x1, y1), (x2, y2)]

    # crescent: the outer circle (256, 256, 220) less the inner one (330, 220, 185); tips where they cross
    (cx, cy, big), (ix, iy, small) = (256.0, 256.0, 220.0), (330.0, 220.0, 185.0)
    dx, dy = ix - cx, iy - cy
    dist = math.hypot(dx, dy)
    along = (dist**2 + big**2 - small**2) / (2 * dist)
    half = math.sqrt(big**2 - along**2)
    mx, my = cx + along * dx / dist, cy + along * dy / dist
    t1 = (mx - half * dy / dist, my + half * dx / dist)
    t2 = (mx + half * dy / dist, my - half * dx / dist)
    crescent = (f"M {t1[0]:.3f} {t1[1]:.3f} A {big} {big} 0 1 1 {t2[0]:.3f} {t2[1]:.3f} "
                f"A {small} {small} 0 1 0 {t1[0]:.3f} {t1[1]:.3f} Z")
    flame = "M 256 36 C 300 150 430 250 370 390 C 330 470 182 470 142 390 C 82 250 212 150 256 36 Z"
    # a pie slice of radius 230 from -20 to 80 degrees around (150, 150): two straight-curved corners
    p0, p1 = _arc_end(150, 150, 230, -20), _arc_end(150, 150, 230, 80)
    pie = f"M 150 150 L {p0[0]:.3f} {p0[1]:.3f} A 230 230 0 0 1 {p1[0]:.3f} {p1[1]:.3f} Z"
    return {
        "curved-leaf": curved_svg([("#15803d", *leaf(70, 420, 440, 80, 300))]),
        "curved-crescent": curved_svg([("#eab308", crescent, [t1, t2])]),
        "curved-flame": curved_svg([("#ea580c", flame, [(256, 36)])]),
        "curved-pie": curved_svg([("#db2777", pie, [(150, 150), p0, p1])]),
        "curved-leaf-on-square": curved_svg([("#1e3a8a", "M 40 40 L 472 40 L 472 472 L 40 472 Z",
                                              [(40, 40), (472, 40), (472, 472), (40, 472)]),
                                             ("#a3e635", *leaf(110, 110, 400, 400, 230))]),
    }


def svg_set() -> dict[str, str]:
    star5 = star(256, 270, 230, 92, 5)
    star8 = star(256, 256, 235, 85, 8, turn=-90 + 11.25)
    arrows = [arrow(40, 170, 430, 70, 190, 150), arrow(470, 380, 400, 50, 150, 120, angle=180)]
    chev = [chevron(256, 150, 400, 180, 80), chevron(256, 330, 400, 180, 80)]
    square = [(40, 40), (472, 40), (472, 472), (40, 472)]
    return {
        "star5": polygon_svg([("#f5c518", star5)]),
        "star5-stroke": polygon_svg([("#f5c518", star5)], stroke=12),
        "star8": polygon_svg([("#d62828", star8)]),
        "star8-stroke": polygon_svg([("#d62828", star8)], stroke=10),
        "arrows": polygon_svg([("#1d4ed8", arrows[0]), ("#16a34a", arrows[1])]),
        "arrows-stroke": polygon_svg([("#1d4ed8", arrows[0]), ("#16a34a", arrows[1])], stroke=10),
        "chevrons": polygon_svg([("#7c3aed", chev[0]), ("#f97316", chev[1])]),
        "chevrons-stroke": polygon_svg([("#7c3aed", chev[0]), ("#f97316", chev[1])], stroke=12),
        "star-on-square": polygon_svg([("#0f766e", square), ("#fb923c", star(256, 266, 200, 80, 5))]),
    }


def stroked_curved_set() -> dict[str, str]:
    """Cartoon-style art: fills outlined by round-joined black strokes whose visible corners are
    where curved and straight sides meet under the stroke (spines, cusps, notches, spikes: OpenMoji's
    cactus, dragon, pineapple). No ``data-vertices``: the corner discs are Shi-Tomasi corners of
    the truth, as for OpenMoji."""
    def svg(paths):
        body = [f'<path d="{d}" fill="{colour}" stroke="#000000" stroke-width="{width}" stroke-linejoin="round" '
                f'stroke-linecap="round"/>' for colour, d, width in paths]
        return ('<svg xmlns="http://www.w3.org/2000/svg" width="512" height="512" viewBox="0 0 512 512">\n'
                + "\n".join(body) + "\n</svg>\n")

    # a cactus-like arm: a vertical trunk side meeting a curved arm in a cusp (both sides of the trunk)
    cusps = ("M 200 470 L 200 300 C 160 300 110 280 100 200 L 100 140 C 100 120 130 120 130 140 L 130 200 "
             "C 140 250 170 262 200 262 L 200 80 C 200 40 300 40 300 80 L 300 200 C 330 200 370 180 380 130 "
             "L 380 90 C 380 70 410 70 410 90 L 410 130 C 400 210 350 238 300 238 L 300 470 Z")
    # a dragon-like back: curved spikes (each side a quadratic) along an arc
    spikes = ["M 40 420"]
    for k in range(6):
        x0 = 40 + 72 * k
        spikes.append(f"Q {x0 + 20} {360 - 8 * k} {x0 + 30} {230 - 10 * k} Q {x0 + 45} {330 - 8 * k} {x0 + 72} {400 - 6 * k}")
    spikes.append("L 472 470 L 40 470 Z")
    # a leaf crown: pointed leaves whose sides bend near the base, straight near the tip
    crown = []
    for k, angle in enumerate((-50, -25, 0, 25, 50)):
        import math
        a = math.radians(angle - 90)
        tx, ty = 256 + 200 * math.cos(a), 300 + 200 * math.sin(a)
        nx, ny = -math.sin(a), math.cos(a)
        bx, by = 256 + 40 * math.cos(a), 300 + 40 * math.sin(a)
        crown.append(f"M {bx + 30 * nx:.2f} {by + 30 * ny:.2f} "
                     f"C {bx + 60 * nx + 60 * math.cos(a):.2f} {by + 60 * ny + 60 * math.sin(a):.2f} "
                     f"{tx + 10 * nx - 60 * math.cos(a):.2f} {ty + 10 * ny - 60 * math.sin(a):.2f} {tx:.2f} {ty:.2f} "
                     f"C {tx - 10 * nx - 60 * math.cos(a):.2f} {ty - 10 * ny - 60 * math.sin(a):.2f} "
                     f"{bx - 60 * nx + 60 * math.cos(a):.2f} {by - 60 * ny + 60 * math.sin(a):.2f} "
                     f"{bx - 30 * nx:.2f} {by - 30 * ny:.2f} Z")
    return {
        "cusps-stroke": svg([("#8bc34a", cusps, 10)]),
        "spikes-stroke": svg([("#2e7d32", " ".join(spikes), 8)]),
        "crown-stroke": svg([("#5c9e31", d, 8) for d in crown] + [("#f4b400", "M 176 300 A 80 80 0 1 0 336 300 A 80 80 0 1 0 176 300 Z", 8)]),
    }


def make_svgs(folder: Path = DATA) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, text in {**svg_set(), **curved_set(), **stroked_curved_set()}.items():
        path = folder / f"{name}.svg"
        path.write_text(text)
        paths.append(path)
    return paths


# --------------------------------------------------------------------------- true vertices

def svg_vertices(text: str, scale: float) -> np.ndarray:
    """(K, 2) x, y at the render scale: every polygon vertex, each stroked polygon's outer miter corners,
    and the tips a path lists in ``data-vertices``."""
    out = []
    for m in re.finditer(r'data-vertices="([^"]*)"', text):
        out.extend(np.array([float(v) for v in p.split(",")]) for p in m.group(1).split())
    for m in re.finditer(r'<polygon points="([^"]+)"([^>]*)/>', text):
        pts = np.array([[float(v) for v in p.split(",")] for p in m.group(1).split()])
        out.extend(pts)
        width = re.search(r'stroke-width="([0-9.]+)"', m.group(2))
        if width:
            half = float(width.group(1)) / 2
            area = 0.5 * np.sum(pts[:, 0] * np.roll(pts[:, 1], -1) - np.roll(pts[:, 0], -1) * pts[:, 1])
            for i in range(len(pts)):
                a, b, c = pts[i - 1], pts[i], pts[(i + 1) % len(pts)]
                n1 = _outward(b - a, area)
                n2 = _outward(c - b, area)
                # the offset lines' intersection: b + half (n1 + n2) / (1 + n1 . n2)
                denom = 1.0 + float(n1 @ n2)
                if denom > 1e-6:
                    out.append(b + half * (n1 + n2) / denom)
                    out.append(b - half * (n1 + n2) / denom)  # the inner corner
    return np.array(out) * scale


def _outward(edge, area):
    n = np.array([edge[1], -edge[0]]) / np.hypot(*edge)
    return n if area > 0 else -n


def detected_vertices(truth: np.ndarray) -> np.ndarray:
    """Corners of a truth raster (OpenMoji): OpenCV's Shi-Tomasi corners of its composite over grey."""
    grey = cv2.cvtColor(composite(truth, (128, 128, 128)), cv2.COLOR_RGB2GRAY)
    found = cv2.goodFeaturesToTrack(grey, maxCorners=400, qualityLevel=0.08, minDistance=2 * DISC, blockSize=7)
    return np.zeros((0, 2)) if found is None else found.reshape(-1, 2)


def disc_mask(shape, vertices: np.ndarray, radius: float) -> np.ndarray:
    mask = np.zeros(shape, np.uint8)
    for x, y in vertices:
        cv2.circle(mask, (int(round(x * 16)), int(round(y * 16))), int(radius * 16), 1, -1, shift=4)
    return mask.astype(bool)


# --------------------------------------------------------------------------- measuring

def composite(rgba: np.ndarray, bg) -> np.ndarray:
    a = rgba[..., 3:4].astype(np.float32) / 255
    return (rgba[..., :3].astype(np.float32) * a + np.float32(bg) * (1 - a) + 0.5).astype(np.uint8)


def magnify(rgb: np.ndarray, size: int) -> np.ndarray:
    return np.clip(cv2.resize(rgb.astype(np.float32), (size, size), interpolation=cv2.INTER_LINEAR) + 0.5,
                   0, 255).astype(np.uint8)


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return float("inf") if mse == 0 else 10 * math.log10(255.0**2 / mse)


def evaluate(svg: Path, crops: Path | None = None, curved: bool = True, at: tuple = ()) -> dict:
    import functools

    import mcdf
    import mcdf.budget
    from mcdf.plugins.corners import polygon_corners

    # the truth at 2048 is drawn at 4096 and reduced: on shared, loaded cores resvg may take longer
    # than the sandbox's limit for untrusted SVGs (30 s), which is no limit for the benchmark's own art
    mcdf.budget.MAX_SVG_SECONDS = max(mcdf.budget.MAX_SVG_SECONDS, 600.0)
    source = mcdf.load_image(svg, input_size=INPUT_SIZE)
    truths = {z: mcdf.load_image(svg, input_size=z * FIELD_SIZE) for z in (2, ZOOM)}
    text = svg.read_text()
    big = ZOOM * FIELD_SIZE
    listed = "<polygon" in text or "data-vertices" in text
    vertices = svg_vertices(text, big / 512.0) if listed else detected_vertices(truths[ZOOM])
    discs = disc_mask((big, big), vertices, DISC)
    row = {"image": svg.stem, "vertices": int(len(vertices)), "results": {}}
    variants = {"today": {}, "corners": {"corners": functools.partial(polygon_corners, curved=curved)}}
    mcdf.encode(source, size=FIELD_SIZE, fit=False)  # untimed: the worker's first encode loads what it uses
    for name, options in variants.items():
        start = time.process_time()  # this worker's CPU time (one thread: pin_threads)
        image = mcdf.encode(source, size=FIELD_SIZE, fit=False, **options)
        row[f"encode {name}"] = time.process_time() - start
        for zoom in (2, ZOOM):
            size = zoom * FIELD_SIZE
            start = time.process_time()
            pixels = mcdf.render(image, width=size, height=size)
            row[f"render {name} {zoom}x"] = time.process_time() - start
            row.setdefault("pixels", {})[(name, zoom)] = pixels
    for bg_name, bg in BACKGROUNDS.items():
        for zoom in (2, ZOOM):
            size = zoom * FIELD_SIZE
            truth = composite(truths[zoom], bg)
            tests = {name: composite(row["pixels"][(name, zoom)], bg) for name in variants}
            tests["raster"] = magnify(composite(source, bg), size)
            for name, test in tests.items():
                err = np.abs(truth.astype(np.int16) - test.astype(np.int16))
                cell = {"psnr": psnr(truth, test), "mae": float(err.mean())}
                if zoom == ZOOM:
                    cell["disc"] = float(err[discs].mean()) if discs.any() else 0.0
                row["results"][f"{name} {zoom}x {bg_name}"] = cell
    pixels = row.pop("pixels")
    row["encoded corners"] = bool(image.corners is not None)
    if crops is not None and (len(vertices) or at):
        row["crops"] = [str(p) for p in crop_picture(svg.stem, truths[ZOOM], pixels, vertices, crops, at=at)]
    return row


#: Background of the crops: mid grey, on which black strokes and light fills both show.
CROP_BACKGROUND = (128, 128, 128)


def crop_picture(stem: str, truth: np.ndarray, pixels: dict, vertices: np.ndarray, folder: Path,
                 side: int = 128, at: tuple = ()) -> list[Path]:
    """Truth | today | with corners, 8x over mid grey, around the vertex whose disc today's render
    gets most wrong (the most rounded corner; not chosen by the corner channels' result), or around
    each of the points ``at`` ((x, y) at 8x) if given."""
    parts = [composite(truth, CROP_BACKGROUND)] + [composite(pixels[(n, ZOOM)], CROP_BACKGROUND)
                                                   for n in ("today", "corners")]
    err = np.abs(parts[1].astype(np.int16) - parts[0].astype(np.int16)).mean(-1)
    big = truth.shape[0]
    if not at:
        worst, best = 0, -1.0
        for i, (vx, vy) in enumerate(vertices):
            x0, y0 = max(0, int(vx) - DISC), max(0, int(vy) - DISC)
            window = err[y0:int(vy) + DISC + 1, x0:int(vx) + DISC + 1]
            if window.size and float(window.mean()) > best:
                worst, best = i, float(window.mean())
        at = [tuple(vertices[worst])]
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for k, (x, y) in enumerate(at):
        x, y = int(x), int(y)
        x0, y0 = min(max(0, x - side // 2), big - side), min(max(0, y - side // 2), big - side)
        gap = np.full((side, 4, 3), 255, np.uint8)
        strip = np.concatenate(sum(([p[y0:y0 + side, x0:x0 + side], gap] for p in parts), [])[:-1], axis=1)
        path = folder / (f"corners-{stem}-8x.png" if len(at) == 1 else f"corners-{stem}-{k}-8x.png")
        cv2.imwrite(str(path), strip[..., ::-1])
        paths.append(path)
    return paths


def stack_pictures(paths: list[Path], out: Path, scale: int = 2) -> Path:
    """The crops one under the other (white gaps), magnified ``scale`` times by pixel repetition."""
    rows = [cv2.imread(str(p)) for p in paths]
    width = max(r.shape[1] for r in rows)
    gap = np.full((6, width, 3), 255, np.uint8)
    rows = [np.pad(r, ((0, 0), (0, width - r.shape[1]), (0, 0)), constant_values=255) for r in rows]
    picture = np.concatenate(sum(([r, gap] for r in rows), [])[:-1], axis=0)
    picture = cv2.resize(picture, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(out), picture)
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, action="append", help="folders of SVGs (default: benchmarks/data/corners)")
    parser.add_argument("--images", default="", help="comma-separated stems (default all)")
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--make-svgs", action="store_true", help="(re)write the polygon SVGs first")
    parser.add_argument("--crops", type=Path, help="write 8x crops over grey (truth | today | corners) here")
    parser.add_argument("--picture", type=Path,
                        help="with --crops: also stack the crops, in the order of --images, into this PNG")
    parser.add_argument("--at", default="",
                        help="with --crops: crop around these points (at 8x) instead of each image's worst "
                             "vertex: 'STEM:x,y;STEM:x,y;...'; the picture follows their order")
    parser.add_argument("--no-curved", action="store_true",
                        help="corners of straight sides only (polygon_corners(curved=False)), to compare")
    args = parser.parse_args(argv)
    if args.make_svgs:
        make_svgs()
    svgs = [p for folder in (args.data or [DATA]) for p in sorted(folder.glob("*.svg"))]
    if args.images:
        wanted = set(args.images.split(","))
        svgs = [s for s in svgs if s.stem in wanted]
    if not svgs:
        print("no SVG files (run with --make-svgs)", file=sys.stderr)
        return 2
    start = time.perf_counter()
    with ProcessPoolExecutor(args.jobs, initializer=pin_threads) as pool:
        points: dict[str, list] = {}
        for item in filter(None, args.at.split(";")):
            stem, xy = item.split(":")
            points.setdefault(stem, []).append(tuple(float(v) for v in xy.split(",")))
        rows = list(pool.map(evaluate, svgs, [args.crops] * len(svgs), [not args.no_curved] * len(svgs),
                             [tuple(points.get(s.stem, ())) for s in svgs]))
    wall = time.perf_counter() - start
    print(f"{len(rows)} images, fields {FIELD_SIZE} from {INPUT_SIZE}; corner discs of {DISC} px at {ZOOM}x "
          f"({wall:.0f} s)\n")
    print("| image | vertices | bg | disc today | disc corners | ratio | raster | 8x PSNR today | corners "
          "| 2x PSNR today | corners |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        for bg in BACKGROUNDS:
            res = r["results"]
            t, c, s = (res[f"{n} {ZOOM}x {bg}"] for n in ("today", "corners", "raster"))
            t2, c2 = res[f"today 2x {bg}"], res[f"corners 2x {bg}"]
            ratio = c["disc"] / t["disc"] if t["disc"] else float("nan")
            print(f"| {r['image']} | {r['vertices']} | {bg} | {t['disc']:.2f} | {c['disc']:.2f} | {ratio:.2f} | "
                  f"{s['disc']:.2f} | {t['psnr']:.2f} | {c['psnr']:.2f} | {t2['psnr']:.2f} | {c2['psnr']:.2f} |")
    for bg in BACKGROUNDS:
        mean = {n: statistics.fmean(r["results"][f"{n} {ZOOM}x {bg}"]["disc"] for r in rows)
                for n in ("today", "corners", "raster")}
        print(f"\nmean corner-disc error over {bg}: today {mean['today']:.2f}, corners {mean['corners']:.2f} "
              f"({mean['corners'] / mean['today']:.2f}x), raster {mean['raster']:.2f}")
    enc = statistics.fmean(r["encode corners"] / r["encode today"] for r in rows)
    ren = statistics.fmean(r[f"render corners {ZOOM}x"] / r[f"render today {ZOOM}x"] for r in rows)
    print(f"encode time with corners / without: {enc:.2f}x; render at {ZOOM}x: {ren:.2f}x (mean of per-image ratios)")
    for r in rows:
        for path in r.get("crops", ()):
            print("wrote", path)
    if args.picture and args.crops:
        order = args.images.split(",") if args.images else [r["image"] for r in rows]
        if points:  # the order of --at
            order = list(dict.fromkeys(item.split(":")[0] for item in filter(None, args.at.split(";"))))
        crops = {r["image"]: [Path(p) for p in r.get("crops", ())] for r in rows}
        print("wrote", stack_pictures([p for n in order for p in crops.get(n, ())], args.picture))
    return 0


if __name__ == "__main__":
    sys.exit(main())
