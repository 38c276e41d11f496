"""Colouring conflicts: what the fallback leaves sharing an ID, and what it costs on screen.

For every SVG: encode at 256 from a 512 raster (``mcdf.encode_file(svg, size=256,
input_size=512)``), hash the .mcdf bytes, and for the images whose colouring needs the
fallback split each conflicting pair's weight into pixel pairs that *touch* (8-neighbours:
the boundary between them is then drawn by the nearest-texel index alone, a texel
staircase) and pairs only within reach (a little bleed). Those images are rendered at 4x and
8x (1024, 2048) over white and over black and compared with the SVG rasterised at that size
and composited the same way (benchmarks/quality.py, artefacts.py): PSNR of the whole image,
and per-block squared errors (blocks of 4 input pixels, 2 texels) are kept so that
``compare`` can score two runs on the same pixels: the union of both runs' conflict zones.

    python benchmarks/conflicts.py run --data DIR [--data DIR ...] --out base.npz [--crops DIR]
    python benchmarks/conflicts.py compare base.npz new.npz
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from pathlib import Path

import cv2
import numpy as np

VIEWS = (1024, 2048)
BACKGROUNDS = {"white": (255, 255, 255), "black": (0, 0, 0)}
BLOCK = 4  # input pixels per error block (2 texels at 512 -> 256)
CROP = 256  # crop side at the 8x view


def composite(rgba: np.ndarray, bg) -> np.ndarray:
    a = rgba[..., 3:4].astype(np.float32) / 255
    return (rgba[..., :3].astype(np.float32) * a + np.float32(bg) * (1 - a) + 0.5).astype(np.uint8)


def _recording_colouring():
    """Wrap the graph colouring stage so that each call's region map, colours and result are kept."""
    import mcdf.plugins.colouring as colouring

    calls = []
    original = colouring.colour_regions

    def recorded(regions, region_colours, *, reach=4.0):
        t0 = time.perf_counter()
        result = original(regions, region_colours, reach=reach)
        calls.append({"regions": regions, "colours": np.asarray(region_colours), "reach": reach,
                      "result": result, "seconds": time.perf_counter() - t0})
        return result

    colouring.colour_regions = recorded  # read when the registry is built (first encode)
    return calls


def conflict_zone(regions: np.ndarray, conflicts, reach: float) -> np.ndarray:
    """Pixels of a conflicting pair's regions within ``reach`` of the other region."""
    r = int(np.ceil(reach))
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    zone = np.zeros(regions.shape, bool)
    for a, b, _ in conflicts:
        ma, mb = (regions == a).astype(np.uint8), (regions == b).astype(np.uint8)
        zone |= (ma & cv2.dilate(mb, kernel)).astype(bool) | (mb & cv2.dilate(ma, kernel)).astype(bool)
    return zone


def touching_weights(regions, colours, conflicts) -> list[int]:
    """8-neighbour pixel pairs of each conflicting pair."""
    from mcdf.plugins.colouring import near_pairs

    n, lo, hi, counts = near_pairs(regions, colours, reach=1.5)
    table = dict(zip(zip(lo.tolist(), hi.tolist()), counts.tolist()))
    return [int(table.get((a, b), 0)) for a, b, _ in conflicts]


def block_sse(truth: np.ndarray, test: np.ndarray, blocks: int) -> np.ndarray:
    err = (truth.astype(np.float64) - test.astype(np.float64)) ** 2
    h = err.shape[0] // blocks
    return err.sum(axis=2).reshape(blocks, h, blocks, h).sum(axis=(1, 3))


def evaluate(svg: Path, calls: list, crops: Path | None, centres: dict) -> tuple[dict, dict]:
    import mcdf
    from mcdf.formats.mcdf_container import encode_bytes

    calls.clear()
    t0 = time.perf_counter()
    image = mcdf.encode_file(svg, size=256, input_size=512)
    encode_s = time.perf_counter() - t0
    row = {"image": svg.stem, "set": svg.parent.name, "sha256": hashlib.sha256(encode_bytes(image)).hexdigest(),
           "method": image.info["colouring"]["method"], "regions": image.info.get("regions"),
           "encode_s": encode_s, "colouring_s": sum(c["seconds"] for c in calls)}
    arrays = {}
    call = calls[-1] if calls else None
    conflicts = call["result"].conflicts if call else []
    if not conflicts:
        return row, arrays
    regions, colours = call["regions"], call["colours"]
    touch = touching_weights(regions, colours, conflicts)
    row["conflicts"] = [[int(a), int(b), int(w), t] for (a, b, w), t in zip(conflicts, touch)]
    row["near_sum"] = int(sum(w for _, _, w in conflicts))
    row["touch_sum"] = int(sum(touch))
    row["touch_pairs"] = int(sum(t > 0 for t in touch))
    side = regions.shape[0]
    blocks = side // BLOCK
    zone = conflict_zone(regions, conflicts, call["reach"])
    arrays["zone"] = zone.reshape(blocks, BLOCK, blocks, BLOCK).any(axis=(1, 3))
    # the worst touching pair's boundary: where a crop looks
    worst = max(range(len(conflicts)), key=lambda i: (touch[i], conflicts[i][2]))
    a, b, _ = conflicts[worst]
    boundary = conflict_zone(regions, [(a, b, 0)], 1.5)
    ys, xs = np.nonzero(boundary)
    row["centre"] = [float(ys.mean() / side), float(xs.mean() / side)] if ys.size else [0.5, 0.5]
    for view in VIEWS:
        truth_rgba = mcdf.load_image(svg, input_size=view)
        for bg_name, bg in BACKGROUNDS.items():
            truth = composite(truth_rgba, bg)
            ours = mcdf.render(image, width=view, background=(*bg, 255))[..., :3]
            err = (truth.astype(np.float64) - ours.astype(np.float64)) ** 2
            row[f"psnr_{view}_{bg_name}"] = float(10 * np.log10(255.0**2 / max(err.mean(), 1e-12)))
            arrays[f"sse_{view}_{bg_name}"] = block_sse(truth, ours, blocks)
            if crops is not None and view == max(VIEWS) and bg_name == "white":
                for tag, (cy, cx) in {"own": row["centre"], **centres.get(svg.stem, {})}.items():
                    y0 = int(np.clip(cy * view - CROP / 2, 0, view - CROP))
                    x0 = int(np.clip(cx * view - CROP / 2, 0, view - CROP))
                    pair = np.concatenate([truth[y0 : y0 + CROP, x0 : x0 + CROP], ours[y0 : y0 + CROP, x0 : x0 + CROP]], 1)
                    cv2.imwrite(str(crops / f"{svg.stem}-{tag}.png"), cv2.cvtColor(pair, cv2.COLOR_RGB2BGR))
    return row, arrays


def run(args) -> int:
    calls = _recording_colouring()
    svgs = [svg for folder in args.data for svg in sorted(Path(folder).glob("*.svg"))]
    if not svgs:
        print("no SVG files", file=sys.stderr)
        return 2
    centres = {}
    if args.crop_centres:
        other = json.loads(str(np.load(args.crop_centres, allow_pickle=False)["rows"]))
        centres = {r["image"]: {"other": r["centre"]} for r in other if "centre" in r}
    if args.crops:
        args.crops.mkdir(parents=True, exist_ok=True)
    rows, arrays = [], {}
    for svg in svgs:
        row, extra = evaluate(svg, calls, args.crops, centres)
        rows.append(row)
        arrays.update({f"{svg.stem}/{k}": v for k, v in extra.items()})
        if "conflicts" in row:
            print(f"{row['image']:24s} {row['method']:24s} near {row['near_sum']:5d} touch {row['touch_sum']:4d} "
                  f"({row['touch_pairs']} pairs) psnr4x {row['psnr_1024_white']:.2f}/{row['psnr_1024_black']:.2f} "
                  f"8x {row['psnr_2048_white']:.2f}/{row['psnr_2048_black']:.2f}  colouring {row['colouring_s'] * 1e3:.1f} ms",
                  flush=True)
    np.savez_compressed(args.out, rows=json.dumps(rows), **arrays)
    fallback = [r for r in rows if "conflicts" in r]
    print(f"{len(rows)} images, {len(fallback)} with conflicts: near {sum(r['near_sum'] for r in fallback)}, "
          f"touch {sum(r['touch_sum'] for r in fallback)}; colouring max "
          f"{max(r['colouring_s'] for r in rows) * 1e3:.1f} ms")
    return 0


def compare(args) -> int:
    a, b = np.load(args.base), np.load(args.new)
    rows_a = {r["image"]: r for r in json.loads(str(a["rows"]))}
    rows_b = {r["image"]: r for r in json.loads(str(b["rows"]))}
    both = [k for k in rows_a if k in rows_b]
    same = [k for k in both if rows_a[k]["sha256"] == rows_b[k]["sha256"]]
    unaffected = [k for k in both if "conflicts" not in rows_a[k]]
    changed_unaffected = [k for k in unaffected if rows_a[k]["sha256"] != rows_b[k]["sha256"]]
    print(f"{len(both)} images in both runs; identical bytes {len(same)}; without fallback {len(unaffected)}, "
          f"of which changed: {changed_unaffected or 'none'}; with fallback: "
          f"{[k for k in both if 'conflicts' in rows_a[k]]}")
    keys = [f"{v}_{bg}" for v in VIEWS for bg in BACKGROUNDS]
    totals = {"near": [0, 0], "touch": [0, 0]}
    zone_sse = {k: [0.0, 0.0, 0] for k in keys}
    print(f"{'image':22s} {'near':>11s} {'touch':>11s} " + " ".join(f"{k:>13s}" for k in keys) + "  (zone PSNR base>new)")
    for name in both:
        ra, rb = rows_a[name], rows_b[name]
        if "conflicts" not in ra and "conflicts" not in rb:
            continue
        near = (ra.get("near_sum", 0), rb.get("near_sum", 0))
        touch = (ra.get("touch_sum", 0), rb.get("touch_sum", 0))
        totals["near"][0] += near[0]; totals["near"][1] += near[1]  # noqa: E702
        totals["touch"][0] += touch[0]; totals["touch"][1] += touch[1]  # noqa: E702
        zones = [z[f"{name}/zone"] for z in (a, b) if f"{name}/zone" in z]
        zone = np.logical_or.reduce(zones)
        cells = []
        for k in keys:
            view = int(k.split("_")[0])
            pixels = zone.sum() * (view // zone.shape[0]) ** 2 * 3
            sse = [z[f"{name}/sse_{k}"][zone].sum() if f"{name}/sse_{k}" in z else np.nan for z in (a, b)]
            zone_sse[k][0] += sse[0]; zone_sse[k][1] += sse[1]; zone_sse[k][2] += pixels  # noqa: E702
            p = [10 * np.log10(255.0**2 * pixels / max(s, 1e-9)) for s in sse]
            cells.append(f"{p[0]:6.2f}>{p[1]:6.2f}")
        print(f"{name:22s} {near[0]:5d}>{near[1]:5d} {touch[0]:5d}>{touch[1]:5d} " + " ".join(cells))
    print(f"{'total':22s} {totals['near'][0]:5d}>{totals['near'][1]:5d} {totals['touch'][0]:5d}>{totals['touch'][1]:5d} "
          + " ".join(f"{10 * np.log10(255.0**2 * p / s0):6.2f}>{10 * np.log10(255.0**2 * p / s1):6.2f}"
                     for s0, s1, p in zone_sse.values()))
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("run")
    p.add_argument("--data", type=Path, action="append", required=True)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--crops", type=Path, help="write 8x crops (truth | render) of each conflict image here")
    p.add_argument("--crop-centres", type=Path, help="also crop at the worst conflicts of this earlier run")
    p = sub.add_parser("compare")
    p.add_argument("base", type=Path)
    p.add_argument("new", type=Path)
    args = parser.parse_args(argv)
    return run(args) if args.command == "run" else compare(args)


if __name__ == "__main__":
    sys.exit(main())
