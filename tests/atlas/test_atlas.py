"""Sprite sheets: ``mcdf.make_atlas`` / ``mcdf atlas``, the frame crop and ``mcdf render --frame``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

import mcdf
from mcdf import testing
from mcdf.atlas import AtlasError, frame_image, make_atlas, pack_rectangles, sheet_stats
from mcdf.cli import cli
from mcdf.model import McdfImage, RenderParameters

BLACK = (0, 0, 0, 255)


def sprites() -> dict[str, np.ndarray]:
    """Three small sprites of different shapes, colours and aspect ratios."""
    a = testing.smiley(64)
    b = testing.draw((48, 64), [testing.disc(24, 20, 14, (40, 90, 220, 255), thickness=None),
                                testing.line((6, 50), (42, 58), 4, BLACK)])
    c = testing.draw(64, [testing.polygon([(8, 56), (32, 6), (56, 56)], (250, 200, 30, 255))],
                     background=(255, 255, 255, 255))
    return {"smiley": a, "tall": b, "tri": c}


@pytest.fixture(scope="module")
def sheet_and_alone():
    found = sprites()
    alone = {name: mcdf.encode(rgba, size=24) for name, rgba in found.items()}
    sheet = make_atlas(list(found.items()), size=24, padding=3)
    return sheet, alone


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = np.mean((a.astype(np.float64) - b) ** 2)
    return float("inf") if mse == 0 else 10 * np.log10(255 ** 2 / mse)


def test_frames_hold_each_sprite_exactly(sheet_and_alone):
    sheet, alone = sheet_and_alone
    assert [f.name for f in sheet.frames] == ["smiley", "tall", "tri"]
    assert sheet.frame_padding == 3
    for f in sheet.frames:
        image = alone[f.name]
        assert (f.width, f.height) == (image.width, image.height)
        assert (f.source_width, f.source_height) == image.source_size
        assert f.cutoff == image.params.cutoff
        crop = frame_image(sheet, f.name)
        np.testing.assert_array_equal(crop.region_fields, image.region_fields)
        np.testing.assert_array_equal(crop.outline, image.outline)
        # indices are remapped into the merged LUT: the colours they name are the same
        np.testing.assert_array_equal(sheet.lut[crop.region_indices], image.lut[image.region_indices])


def test_padding_repeats_the_edge_and_frames_keep_apart(sheet_and_alone):
    sheet, _ = sheet_and_alone
    p = sheet.frame_padding
    for f in sheet.frames:
        inner = sheet.region_fields[:, f.y:f.y + f.height, f.x:f.x + f.width]
        grown = sheet.region_fields[:, f.y - p:f.y + f.height + p, f.x - p:f.x + f.width + p]
        np.testing.assert_array_equal(grown, np.pad(inner, ((0, 0), (p, p), (p, p)), mode="edge"))
    boxes = [(f.x - p, f.y - p, f.x + f.width + p, f.y + f.height + p) for f in sheet.frames]
    for i, a in enumerate(boxes):
        assert a[0] >= 0 and a[1] >= 0 and a[2] <= sheet.width and a[3] <= sheet.height
        for b in boxes[i + 1:]:
            assert a[2] <= b[0] or b[2] <= a[0] or a[3] <= b[1] or b[3] <= a[1]


def test_uncovered_texels_are_transparent(sheet_and_alone):
    sheet, _ = sheet_and_alone
    covered = np.zeros((sheet.height, sheet.width), bool)
    p = sheet.frame_padding
    for f in sheet.frames:
        covered[max(f.y - p, 0):f.y + f.height + p, max(f.x - p, 0):f.x + f.width + p] = True
    if (~covered).any():
        assert (sheet.lut[sheet.region_indices[:, ~covered]][..., 3] == 0).all()


def test_render_frame_looks_like_the_sprite_alone(sheet_and_alone):
    sheet, alone = sheet_and_alone
    black = (0, 0, 0, 255)
    for name, image in alone.items():
        want = mcdf.render(image, scale=2, background=black)
        got = mcdf.render(sheet, frame=name, scale=2, background=black)
        assert got.shape == want.shape
        assert psnr(got, want) >= 38
        np.testing.assert_array_equal(got, want)  # the crop is the sprite's own fields: exactly
        fx = dict(shadow=(2, 2, 1.5, (0, 0, 0, 128)), outline_colour=(200, 0, 0, 255))
        assert psnr(mcdf.render(sheet, frame=name, width=80, **fx),
                    mcdf.render(image, width=80, **fx)) == float("inf")


def test_sheet_round_trips_through_the_file(sheet_and_alone, tmp_path):
    sheet, _ = sheet_and_alone
    mcdf.write_mcdf(sheet, tmp_path / "s.mcdf")
    again = mcdf.read_mcdf(tmp_path / "s.mcdf")
    assert again.frames == sheet.frames and again.frame_padding == sheet.frame_padding
    np.testing.assert_array_equal(again.region_fields, sheet.region_fields)


def test_unknown_frame_and_no_frames():
    sheet = make_atlas([("one", testing.smiley(32))], size=16)
    with pytest.raises(ValueError, match="no frame named 'two'.*'one'"):
        mcdf.render(sheet, frame="two")
    with pytest.raises(ValueError, match="has no frames"):
        mcdf.render(mcdf.encode(testing.smiley(32), size=16), frame="one")


def test_packer_places_without_overlap_within_the_limit():
    rng = np.random.default_rng(3)
    sizes = [tuple(int(v) for v in rng.integers(5, 60, 2)) for _ in range(40)]
    w, h, pos = pack_rectangles(sizes, 512)
    assert w <= 512 and h <= 512
    area = np.zeros((h, w), np.int32)
    for (x, y), (sw, sh) in zip(pos, sizes):
        area[y:y + sh, x:x + sw] += 1
    assert area.max() == 1
    assert w * h <= 1.35 * sum(a * b for a, b in sizes)
    with pytest.raises(AtlasError, match="do not fit in 64x64"):
        pack_rectangles(sizes, 64)
    with pytest.raises(AtlasError, match="larger than --max-size 40"):
        pack_rectangles([(50, 10)], 40)


def test_animated_gif_frames_are_named_by_number(tmp_path):
    frames = [Image.fromarray(testing.draw(32, [testing.disc(8 + 8 * i, 16, 6, (220, 40, 40, 255))],
                                           background=(255, 255, 255, 255))[..., :3]) for i in range(3)]
    path = tmp_path / "walk.gif"
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=100, loop=0)
    sheet = make_atlas([path], size=16)
    assert [f.name for f in sheet.frames] == ["walk-0", "walk-1", "walk-2"]
    crops = [frame_image(sheet, f"walk-{i}") for i in range(3)]
    assert not np.array_equal(crops[0].region_fields, crops[2].region_fields)  # the disc moved


def test_frames_of_different_outline_colours_keep_them():
    red_ink = testing.draw(48, [testing.disc(24, 24, 16, (250, 200, 30, 255), thickness=None),
                                testing.disc(24, 24, 16, (120, 20, 10, 255), thickness=3)])
    black_ink = testing.smiley(48)
    alone = {n: mcdf.encode(rgba, size=24) for n, rgba in (("a", red_ink), ("b", black_ink))}
    # the premise: the two sprites' outlines have different colours (else the test shows nothing)
    assert alone["a"].params.outline_colour != alone["b"].params.outline_colour
    sheet = make_atlas([("a", red_ink), ("b", black_ink)], size=24)
    assert sheet.outline_indices is not None
    for name, image in alone.items():
        np.testing.assert_array_equal(mcdf.render(sheet, frame=name, scale=2), mcdf.render(image, scale=2))


def test_too_many_colours_and_clashing_names():
    def many(offset):
        lut = np.zeros((200, 4), np.uint8)
        lut[:, 0], lut[:, 1], lut[:, 3] = np.arange(200), offset, 255
        idx = (np.arange(4 * 20 * 20) % 200).reshape(4, 20, 20).astype(np.uint8)
        return McdfImage(np.zeros((4, 20, 20), np.uint8), idx, lut, RenderParameters(outline_metric="none"))

    with pytest.raises(AtlasError, match="401 distinct colours, more than the 256"):
        make_atlas([("a", many(1)), ("b", many(2))])
    with pytest.raises(AtlasError, match="two frames would be named 'a'"):
        make_atlas([("a", many(1)), ("a", many(1))])


def test_different_settings_are_refused():
    a = mcdf.encode(testing.smiley(32), size=16)
    b = mcdf.encode(testing.smiley(32), size=16, spread=2)
    with pytest.raises(AtlasError, match="spread 2.0, frame .a. 4.0: a sheet needs one setting"):
        make_atlas([("a", a), ("b", b)])


# --------------------------------------------------------------------------- command line


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


@pytest.fixture
def sprite_files(tmp_path) -> list[Path]:
    paths = []
    for name, rgba in sprites().items():
        path = tmp_path / "in" / f"{name}.png"
        path.parent.mkdir(exist_ok=True)
        Image.fromarray(rgba).save(path)
        paths.append(path)
    return paths


def test_atlas_and_render_frame_cli(sprite_files, tmp_path):
    out = tmp_path / "sheet.mcdf"
    result = run("atlas", tmp_path / "in", "-o", out, "--size", 24, "--padding", 2)
    assert result.exit_code == 0, result.output
    assert "3 frames in" in result.output
    sheet = mcdf.read_mcdf(out)
    assert sorted(f.name for f in sheet.frames) == ["smiley", "tall", "tri"]
    assert sheet_stats(sheet)["ratio"] < 2
    png = tmp_path / "tall.png"
    result = run("render", out, "--frame", "tall", "-o", png, "--background", "black")
    assert result.exit_code == 0, result.output
    alone = mcdf.encode_file(sprite_files[1], size=24)
    want = mcdf.render(alone, background=(0, 0, 0, 255))
    got = np.array(Image.open(png).convert("RGBA"))
    assert psnr(got, want) >= 38
    result = run("render", out, "-o", tmp_path / "whole.png")
    assert result.exit_code == 0 and Image.open(tmp_path / "whole.png").size == sheet.source_size


def test_cli_errors_are_one_line_exit_2(sprite_files, tmp_path):
    out = tmp_path / "sheet.mcdf"
    result = run("atlas", *sprite_files, "-o", out, "--size", 24, "--max-size", 40)
    assert result.exit_code == 2 and not out.exists()
    errors = [line for line in result.output.splitlines() if not line.startswith("mcdf: warning:")]
    assert errors == [f"mcdf: error: {out}: 3 frames (2880 texels with padding) do not fit in 40x40 texels; "
                      "raise --max-size or lower --size"]
    assert run("atlas", *sprite_files, "-o", out, "--size", 24).exit_code == 0
    result = run("render", out, "--frame", "nope", "-o", tmp_path / "x.png")
    assert result.exit_code == 2 and len(result.output.strip().splitlines()) == 1
    assert f"{out}: has no frame named 'nope'" in result.output
    single = tmp_path / "one.mcdf"
    assert run("encode", sprite_files[0], "-o", single, "--size", 16).exit_code == 0
    result = run("render", single, "--frame", "smiley", "-o", tmp_path / "x.png")
    assert result.exit_code == 2 and f"{single}: has no frames" in result.output
    assert len(result.output.strip().splitlines()) == 1
    result = run("atlas", sprite_files[0], "-o", tmp_path / "sheet.png")
    assert result.exit_code == 2 and "must be a .mcdf file" in result.output
    result = run("atlas", tmp_path / "missing.png", "-o", out)
    assert result.exit_code == 2 and "missing.png: no such file" in result.output


# --------------------------------------------------------------------------- export


@pytest.mark.parametrize("fmt, layout", [("png-set", "paper"), ("png-set", "packed"), ("ktx2", "separate")])
def test_export_writes_the_sheet_once_with_its_frames(sheet_and_alone, tmp_path, fmt, layout):
    import json

    from mcdf.formats.mcdf_container import encode_bytes

    sheet, _ = sheet_and_alone
    out = tmp_path / "sheet"
    mcdf.export_image(sheet, out, format=fmt, layout=layout)
    sidecar = json.loads((out / "mcdf.json").read_text())
    assert (sidecar["width"], sidecar["height"]) == (sheet.width, sheet.height)
    assert sidecar["frames"] == [f.to_dict() for f in sheet.frames] and sidecar["frame_padding"] == 3
    packer = json.loads((out / "mcdf_frames.json").read_text())
    assert set(packer["frames"]) == {f.name for f in sheet.frames}
    tall = next(f for f in sheet.frames if f.name == "tall")
    assert packer["frames"]["tall"]["frame"] == {"x": tall.x, "y": tall.y, "w": tall.width, "h": tall.height}
    assert packer["meta"]["size"] == {"w": sheet.width, "h": sheet.height}
    assert packer["frames"]["tall"]["rotated"] is False
    assert encode_bytes(mcdf.import_image(out)) == encode_bytes(sheet)  # frames come back


def test_a_bad_frame_table_in_the_sidecar_is_refused(sheet_and_alone, tmp_path):
    import json

    sheet, _ = sheet_and_alone
    out = tmp_path / "sheet"
    mcdf.export_image(sheet, out, format="png-set")
    sidecar = json.loads((out / "mcdf.json").read_text())
    sidecar["frames"][1]["x"] = sidecar["frames"][0]["x"]
    sidecar["frames"][1]["y"] = sidecar["frames"][0]["y"]
    (out / "mcdf.json").write_text(json.dumps(sidecar))
    with pytest.raises(mcdf.McdfFormatError, match="overlap"):
        mcdf.import_image(out)
    del sidecar["frame_padding"]
    (out / "mcdf.json").write_text(json.dumps(sidecar))
    with pytest.raises(mcdf.McdfFormatError, match="come together"):
        mcdf.import_image(out)


# --------------------------------------------------------------------------- corner channels (spec 8.9)

CORNER_ART = Path(__file__).resolve().parents[2] / "benchmarks" / "data" / "corners"


@pytest.fixture(scope="module")
def corner_sheet():
    """A sheet of two polygon sprites with corner channels and one sprite without them."""
    alone = {name: mcdf.encode_file(CORNER_ART / f"{name}.svg", size=40, corners="polygon")
             for name in ("star5", "arrows")}
    alone["smiley"] = mcdf.encode(testing.smiley(64), size=32)
    assert alone["star5"].corners is not None and alone["smiley"].corners is None
    sheet = make_atlas(list(alone.items()), padding=4)
    return sheet, alone


def test_a_sheet_keeps_each_frames_corner_channels_and_is_neutral_elsewhere(corner_sheet):
    sheet, alone = corner_sheet
    assert sheet.corners is not None and sheet.corners.shape == (2, sheet.height, sheet.width)
    p = sheet.frame_padding
    carried = np.zeros((sheet.height, sheet.width), bool)
    for f in sheet.frames:
        image = alone[f.name]
        crop = frame_image(sheet, f.name)
        if image.corners is None:
            assert crop.corners is None  # all neutral: the sprite as it was
            continue
        np.testing.assert_array_equal(crop.corners, image.corners)
        grown = sheet.corners[:, f.y - p:f.y + f.height + p, f.x - p:f.x + f.width + p]
        np.testing.assert_array_equal(grown, np.pad(image.corners, ((0, 0), (p, p), (p, p)), mode="edge"))
        carried[f.y - p:f.y + f.height + p, f.x - p:f.x + f.width + p] = True
    assert (sheet.corners[0][~carried] == 255).all() and (sheet.corners[1][~carried] == 0).all()


def test_frames_of_a_corner_sheet_render_as_the_sprites_alone(corner_sheet, tmp_path):
    sheet, alone = corner_sheet
    mcdf.write_mcdf(sheet, tmp_path / "sheet.mcdf")
    again = mcdf.read_mcdf(tmp_path / "sheet.mcdf")
    assert np.array_equal(again.corners, sheet.corners)
    for name, image in alone.items():
        want = mcdf.render(image, width=8 * image.width, background=BLACK)  # 8x: the corners show
        np.testing.assert_array_equal(mcdf.render(again, frame=name, width=8 * image.width, background=BLACK), want)
    star = alone["star5"]
    rounded = mcdf.render(McdfImage(**{**star.__dict__, "corners": None}), width=320, background=BLACK)
    assert np.abs(rounded.astype(int) - mcdf.render(again, frame="star5", width=320, background=BLACK)).max() > 64


def test_a_sheet_without_corner_frames_has_none(sheet_and_alone):
    sheet, _ = sheet_and_alone
    assert sheet.corners is None


def test_atlas_cli_corners_option(tmp_path):
    out = tmp_path / "sheet.mcdf"
    result = run("atlas", CORNER_ART / "star5.svg", CORNER_ART / "chevrons.svg", "-o", out, "--size", 32,
                 "--corners", "polygon")
    assert result.exit_code == 0, result.output
    sheet = mcdf.read_mcdf(out)
    assert sheet.corners is not None
    for f in sheet.frames:
        alone = mcdf.encode_file(CORNER_ART / f"{f.name}.svg", size=32, corners="polygon")
        np.testing.assert_array_equal(frame_image(sheet, f.name).corners, alone.corners)
