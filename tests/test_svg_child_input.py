"""The SVG rasteriser's child reads its options from a plain header line, not JSON (``_child_input``).

The header carries the size, the dpi, the rendering thread's stack and the resources folder
by its length in bytes, so a folder named with spaces or a newline reaches resvg intact; and
the child imports no :mod:`json` (half its start-up CPU).
"""

from __future__ import annotations

import pytest
from PIL import Image

import mcdf
from mcdf import sandbox
from mcdf.plugins import sources

GREEN = (0, 255, 0, 255)


@pytest.mark.parametrize("name", ["plain", "two words", "line\nbreak", "caf\u00e9 1 2 3"])
def test_the_resources_folder_reaches_resvg_whatever_its_name(tmp_path, name):
    folder = tmp_path / name
    folder.mkdir()
    Image.new("RGBA", (8, 8), GREEN).save(folder / "inside.png")
    svg = folder / "sprite.svg"
    svg.write_text('<svg xmlns="http://www.w3.org/2000/svg" width="16" height="16">'
                   '<image href="inside.png" width="16" height="16"/></svg>')
    rgba = mcdf.load_image(svg, input_size=16)
    assert tuple(rgba[8, 8]) == GREEN  # the relative image was found in the folder


def test_the_header_holds_size_dpi_stack_and_the_folder_by_length(tmp_path):
    folder = tmp_path / "a b\nc"
    payload = sources._child_input("<svg/>", folder, 640, 480, 1 << 20)
    head, _, rest = payload.partition(b"\n")
    assert head.split() == [b"640", b"480", b"96.0", b"1048576", b"1", str(len(str(folder).encode())).encode()]
    assert rest == str(folder).encode() + b"<svg/>"


def test_the_child_reads_it_without_importing_json(tmp_path):
    """The child program up to resvg's import, run as the sandbox runs it, reports the options it parsed."""
    folder = tmp_path / "x y"
    program = sources._RESVG_CHILD.split("import resvg_py", 1)[0] + (
        "sys.stdout.write(repr((_options, _stack, _svg, 'json' in sys.modules)))\n")
    out = sandbox.run_child(program, sources._child_input("<svg>\u00e9</svg>", folder, 32, 16, 1 << 21),
                            max_memory=1 << 30, max_seconds=10)
    options, stack, svg, json_loaded = eval(out.decode())  # noqa: S307 (our own child's repr)
    assert options == {"width": 32, "height": 16, "dpi": 96.0, "skip_system_fonts": True,
                       "resources_dir": str(folder)}
    assert stack == 1 << 21 and svg == "<svg>\u00e9</svg>".encode() and json_loaded is False
