"""Inputs of every odd kind, through ``mcdf encode`` and the library: a one-line error or a correct result.

Each case is built in code. Errors: exit status 2, one line on stderr naming the file, no
output file. Results: exit status 0 and a property of the output (size, colours,
transparency) checked on the written ``.mcdf`` and its render.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

import mcdf
from mcdf import testing
from mcdf.cli import cli

SMILEY = testing.smiley(96)


def pinwheel(n: int = 5, size: int = 96) -> np.ndarray:
    """``n`` wedges of different colours meeting at the centre: at the hub every wedge touches every other."""
    colours = [(230, 40, 40, 255), (40, 200, 40, 255), (40, 40, 230, 255), (230, 200, 40, 255), (200, 40, 200, 255),
               (40, 200, 200, 255)]
    c, r = size / 2, size * 0.6
    shapes = []
    for k in range(n):
        a0, a1 = 2 * math.pi * k / n, 2 * math.pi * (k + 1) / n
        arc = [(c + r * math.cos(a0 + (a1 - a0) * t / 16), c + r * math.sin(a0 + (a1 - a0) * t / 16)) for t in range(17)]
        shapes.append(testing.polygon([(c, c)] + arc, colours[k]))
    return testing.draw(size, shapes)


def write_case(name: str, folder) -> "Path":  # noqa: F821
    """Write the input file of case ``name`` into ``folder``; returns its path."""
    path = folder / name
    smiley = Image.fromarray(SMILEY)
    if name == "empty.png":
        path.write_bytes(b"")
    elif name == "text.png":
        path.write_text("this is not an image\n")
    elif name == "one_pixel.png":
        Image.new("RGBA", (1, 1), (255, 0, 0, 255)).save(path)
    elif name == "transparent.png":
        Image.new("RGBA", (64, 64), (0, 0, 0, 0)).save(path)
    elif name == "single_colour.png":
        Image.new("RGB", (64, 48), (30, 120, 200)).save(path)
    elif name == "grey_L.png":
        smiley.convert("L").save(path)
    elif name == "grey_LA.png":
        smiley.convert("LA").save(path)
    elif name == "grey_I16.png":  # 16-bit greyscale: Pillow's mode I;16
        cv2.imwrite(str(path), np.asarray(smiley.convert("L")).astype(np.uint16) * 257)
    elif name == "rgb16.png":  # 16 bits a channel, no alpha
        cv2.imwrite(str(path), (SMILEY[..., 2::-1].astype(np.uint16) * 257))
    elif name == "rgba16.png":
        cv2.imwrite(str(path), (SMILEY[..., [2, 1, 0, 3]].astype(np.uint16) * 257))
    elif name == "palette_transparency.png":
        pal = smiley.convert("RGBA").quantize(8)
        index = pal.getpixel((0, 0))  # the transparent corner's palette entry
        pal.save(path, transparency=index)
    elif name == "cmyk.jpg":
        smiley.convert("RGB").convert("CMYK").save(path, quality=95)
    elif name == "wide_4000x3.png":
        Image.fromarray(testing.draw((4000, 3), [testing.line((2, 1.5), (3998, 1.5), 1, testing.BLACK)],
                                     background=testing.WHITE)).save(path)
    elif name == "pinwheel5.png":
        Image.fromarray(pinwheel(5)).save(path)
    elif name == "no_outline.png":
        Image.fromarray(testing.draw(96, [testing.disc(48, 48, 30, testing.RED),
                                          testing.disc(40, 40, 10, testing.BLUE)])).save(path)
    elif name == "outline_only.png":
        Image.fromarray(testing.draw(96, [testing.disc(48, 48, 30, testing.BLACK, thickness=4),
                                          testing.line((10, 86), (86, 86), 3, testing.BLACK)])).save(path)
    else:  # pragma: no cover
        raise KeyError(name)
    assert path.exists()
    return path


ERRORS = {  # case -> what the one-line error says
    "empty.png": "not an image Pillow can read",
    "text.png": "not an image Pillow can read",
}
RESULTS = ["one_pixel.png", "transparent.png", "single_colour.png", "grey_L.png", "grey_LA.png", "grey_I16.png",
           "rgb16.png", "rgba16.png", "palette_transparency.png", "cmyk.jpg", "wide_4000x3.png", "pinwheel5.png",
           "no_outline.png", "outline_only.png"]


def encode_cli(path, out, *extra):
    return CliRunner().invoke(cli, ["encode", str(path), "-o", str(out), "--size", "64", *map(str, extra)])


@pytest.mark.parametrize("name", sorted(ERRORS))
def test_unreadable_inputs_are_one_line_errors(name, tmp_path):
    path = write_case(name, tmp_path)
    result = encode_cli(path, tmp_path / "out.mcdf")
    assert result.exit_code == 2
    assert result.stderr.splitlines() == [f"mcdf: error: {path}: {ERRORS[name]}"]
    assert "Traceback" not in result.output and not (tmp_path / "out.mcdf").exists()
    with pytest.raises(mcdf.InputImageError, match=ERRORS[name]):
        mcdf.load_image(path)


def check_result(name: str, rgba: np.ndarray, image: mcdf.McdfImage, render: np.ndarray) -> None:
    """The property each odd input's correct result must have."""
    h, w = rgba.shape[:2]
    assert image.source_size == (w, h) and render.shape == (h, w, 4)
    opaque = render[..., 3] > 127
    rgb = render[..., :3].astype(int)
    dark = opaque & (rgb.max(axis=-1) < 60)
    if name == "one_pixel.png":
        assert (w, h) == (1, 1) and image.lut.tolist() == [[255, 0, 0, 255]]
        assert render[0, 0].tolist() == [255, 0, 0, 255]
    elif name == "transparent.png":
        assert image.lut[:, 3].max() == 0 and render[..., 3].max() == 0
    elif name == "single_colour.png":
        assert (image.width, image.height) == (64, 48) and image.lut.tolist() == [[30, 120, 200, 255]]
        assert (render == [30, 120, 200, 255]).all()
    elif name in ("grey_L.png", "grey_I16.png", "grey_LA.png"):
        assert (image.lut[:, 0] == image.lut[:, 1]).all() and (image.lut[:, 1] == image.lut[:, 2]).all()
        assert (rgb[..., 0] == rgb[..., 1]).all() and (rgb[..., 1] == rgb[..., 2]).all()
        if name == "grey_LA.png":
            assert render[0, 0, 3] == 0 and render[48, 48, 3] == 255
        else:
            assert (render[..., 3] == 255).all()
    elif name in ("rgb16.png", "rgba16.png"):
        np.testing.assert_array_equal(rgba[..., :3], SMILEY[..., :3])  # the top 8 bits, exactly
        if name == "rgba16.png":
            np.testing.assert_array_equal(rgba[..., 3], SMILEY[..., 3])
            assert render[0, 0, 3] == 0 and render[48, 48, 3] == 255
        else:
            assert (rgba[..., 3] == 255).all()
    elif name == "palette_transparency.png":
        assert rgba[0, 0, 3] == 0 and render[0, 0, 3] == 0 and render[48, 30, 3] == 255
        assert dark.any()  # the smiley's outline survives the palette
    elif name == "cmyk.jpg":
        assert (rgba[..., 3] == 255).all()
        assert np.abs(rgba[..., :3].astype(int) - SMILEY[..., :3]).mean() < 8  # colours come back (JPEG is lossy)
    elif name == "wide_4000x3.png":
        assert (image.width, image.height) == (64, 1)  # --size is the longest side; the short one is at least 1
        assert (render[..., 3] == 255).all()
    elif name == "pinwheel5.png":
        assert len(image.lut) >= 5 and any("had to share a region ID" in w for w in image.info["warnings"])
    elif name == "no_outline.png":
        assert not dark.any()  # no outline is invented
        assert {(234, 90, 71), (60, 100, 230)} <= {tuple(c[:3]) for c in image.lut.tolist()}
    elif name == "outline_only.png":
        assert image.lut[:, 3].max() == 0  # no colour regions, only the transparent background
        assert dark.mean() > 0.05 and render[0, 0, 3] == 0 and render[48, 48, 3] == 0


#: Odd inputs that are honestly not flat-colour art at their size or source, and what they say.
EXPECTED_WARNINGS = {"one_pixel.png": "magnified 64x", "cmyk.jpg": "lossy source"}


@pytest.mark.parametrize("name", RESULTS)
def test_odd_inputs_give_a_correct_result(name, tmp_path):
    path = write_case(name, tmp_path)
    out = tmp_path / "out.mcdf"
    result = encode_cli(path, out)
    assert result.exit_code == 0, result.output
    assert result.stdout.startswith(f"{path} -> {out} (")
    warnings = [line for line in result.stderr.splitlines() if line]
    if name == "pinwheel5.png":  # more regions than four IDs can separate: a warning, still exit 0
        assert len(warnings) == 1 and warnings[0].startswith(f"mcdf: warning: {path}: ")
        assert "had to share a region ID" in warnings[0]
    elif name in EXPECTED_WARNINGS:  # an honest one-line warning (issue 11 item 4), still exit 0
        assert len(warnings) == 1 and warnings[0].startswith(f"mcdf: warning: {path}: ")
        assert EXPECTED_WARNINGS[name] in warnings[0]
    else:
        assert warnings == []
    image = mcdf.read_mcdf(out)
    rgba = mcdf.load_image(path, input_size=128)  # the CLI's working size: 2 x --size
    check_result(name, rgba, image, mcdf.render(image))

    # The library gives the same image.
    again = mcdf.encode(rgba, size=64)
    np.testing.assert_array_equal(again.region_indices, image.region_indices)
    np.testing.assert_array_equal(again.lut, image.lut)
