"""GL vs CPU renderer speed: a 2048x2048 view from 256x256 fields, in-process.

    python benchmarks/gl_speed.py [--size 2048] [--fields 256] [--repeats 9] [--cpu-repeats 5]

Each bundled OpenMoji example is encoded once (512 input, 256 fields); then each renderer
draws the same view, and the median of the runs is printed side by side with the ratio.
The GL time includes uploading the textures, drawing and reading the pixels back; it
excludes making the OSMesa context and compiling the shaders, which happens once per process
and is printed separately. Both renderers use every core (llvmpipe its threads, OpenCV its).
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import mcdf
from mcdf.plugins import render_gl
from mcdf.plugins.render_cpu import render_cpu

ROOT = Path(__file__).resolve().parent.parent


def median_ms(function, repeats: int) -> float:
    function()  # warm up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return 1000 * statistics.median(times)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--size", type=int, default=2048, help="output side, pixels")
    parser.add_argument("--fields", type=int, default=256, help="field side, texels")
    parser.add_argument("--repeats", type=int, default=9)
    parser.add_argument("--cpu-repeats", type=int, default=5)
    parser.add_argument("--images", type=int, default=6)
    args = parser.parse_args(argv)

    start = time.perf_counter()
    context = render_gl.get_context()  # StageError (one line) where there is no GL
    made = time.perf_counter() - start
    print(f"GL: {context.renderer}, OpenGL {context.version}, GLSL {context.glsl}")
    print(f"context + shader compile (once per process): {1000 * made:.0f} ms\n")

    n, rows = args.size, []
    for svg in sorted((ROOT / "examples" / "openmoji").glob("*.svg"))[: args.images]:
        image = mcdf.encode(mcdf.load_image(svg, input_size=2 * args.fields), size=args.fields)
        gl_ms = median_ms(lambda: render_gl.render_gl(image, width=n, height=n), args.repeats)
        cpu_ms = median_ms(lambda: render_cpu(image, width=n, height=n), args.cpu_repeats)
        rows.append((svg.stem, gl_ms, cpu_ms))

    print(f"{n}x{n} from {args.fields}x{args.fields} fields, median of {args.repeats} (GL) / "
          f"{args.cpu_repeats} (CPU) runs, ms\n")
    print("| image | GL | CPU | CPU / GL |")
    print("|---|---|---|---|")
    for name, gl_ms, cpu_ms in rows:
        print(f"| {name} | {gl_ms:.0f} | {cpu_ms:.0f} | {cpu_ms / gl_ms:.1f}x |")
    gl_med = statistics.median(r[1] for r in rows)
    cpu_med = statistics.median(r[2] for r in rows)
    print(f"| **median** | **{gl_med:.0f}** | **{cpu_med:.0f}** | **{cpu_med / gl_med:.1f}x** |")


if __name__ == "__main__":
    main()
