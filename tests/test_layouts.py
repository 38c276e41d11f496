"""Texture layouts (``mcdf.layouts``, spec #layouts): exact packing, byte placement, memory."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import mcdf
from mcdf import layouts, testing
from mcdf.formats.mcdf_container import encode_bytes
from mcdf.model import McdfImage, RenderParameters


def random_image(*, bits=8, outline=True, outline_indices=True, lut_size=12, width=9, height=7, seed=0):
    """Arbitrary (not smooth) samples, so that every byte's place matters."""
    rng = np.random.default_rng(seed)
    dtype = np.uint8 if bits == 8 else np.uint16
    top = np.iinfo(dtype).max
    lut = rng.integers(0, 255, (lut_size, 4), endpoint=True).astype(np.uint8)
    return McdfImage(
        region_fields=rng.integers(0, top, (4, height, width), endpoint=True).astype(dtype),
        region_indices=rng.integers(0, min(lut_size, 16), (4, height, width)).astype(np.uint8),
        lut=lut,
        params=RenderParameters(outline_metric="relsdf" if outline else "none", cutoff=0.55),
        outline=rng.integers(0, top, (height, width), endpoint=True).astype(dtype) if outline else None,
        outline_indices=(rng.integers(0, lut_size, (height, width)).astype(np.uint8)
                         if outline and outline_indices else None),
        source_size=(4 * width, 4 * height),
        info={"note": "layouts"},
    )


CASES = {
    "u8": {},
    "u8-one-outline-colour": {"outline_indices": False},
    "u8-no-outline": {"outline": False},
    "u8-full-lut": {"lut_size": 16, "width": 10, "height": 8},
}


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("layout", layouts.LAYOUTS)
def test_unpack_inverts_pack_exactly(layout, case):
    image = random_image(**CASES[case])
    textures = layouts.pack(image, layout)
    back = layouts.unpack(textures, source_size=image.source_size, info=image.info)
    assert encode_bytes(back) == encode_bytes(image)


@pytest.mark.parametrize("outline", [True, False])
def test_sixteen_bit_files_fit_the_separate_layout_only(outline):
    image = random_image(bits=16, outline=outline)
    textures = layouts.pack(image, "separate")
    assert textures.textures["mcdf_fields"].dtype == np.uint16
    back = layouts.unpack(textures, source_size=image.source_size, info=image.info)
    assert encode_bytes(back) == encode_bytes(image)
    for layout in ("paper", "packed"):
        assert "16-bit" in layouts.unsupported_reason(image, layout)
        with pytest.raises(ValueError, match="16-bit"):
            layouts.pack(image, layout)


def test_separate_layout_places_the_outline_index_beside_the_outline():
    image = random_image()
    t = layouts.pack(image, "separate").textures
    np.testing.assert_array_equal(t["mcdf_outline"][..., 0], image.outline)
    np.testing.assert_array_equal(t["mcdf_outline"][..., 1], image.outline_indices)
    np.testing.assert_array_equal(t["mcdf_indices"][2, 3], image.region_indices[:, 2, 3])
    np.testing.assert_array_equal(t["mcdf_lut"][0], image.lut)
    sixteen = layouts.pack(random_image(bits=16), "separate").textures["mcdf_outline"]
    assert sixteen.dtype == np.uint16 and (sixteen[..., 1] % 257 == 0).all()  # index i as i * 257: i / 255


def test_paper_layout_keeps_the_lut_in_quarters_of_one_channel():
    image = random_image(width=9, height=7, lut_size=12)
    outline = layouts.pack(image, "paper").textures["mcdf_outline"]
    quarter = 9 * 7 // 4  # 15 texels
    g = outline[..., 1].reshape(-1)
    for k in range(4):
        for i in (0, 5, 11):
            at = k * quarter + i
            assert g[at] == image.lut[i, k]
            assert outline[at // 9, at % 9, 1] == image.lut[i, k]  # row-major texel (p mod w, p div w)
    assert (g[12:quarter] == 0).all()  # past N in a quarter
    np.testing.assert_array_equal(outline[..., 2], image.outline_indices)
    assert (outline[..., 3] == 255).all()


def test_packed_layout_puts_two_region_indices_in_a_byte():
    image = random_image()
    outline = layouts.pack(image, "packed").textures["mcdf_outline"]
    x = image.region_indices.astype(int)
    np.testing.assert_array_equal(outline[..., 1], x[0] + 16 * x[1])
    np.testing.assert_array_equal(outline[..., 2], x[2] + 16 * x[3])
    np.testing.assert_array_equal(outline[..., 3], image.outline_indices)


def test_layouts_refuse_what_they_cannot_hold():
    many = random_image(lut_size=40)
    many.region_indices[1, 0, 0] = 16
    assert "4 bits" in layouts.unsupported_reason(many, "packed")
    # outline colours may sit past 15: only region indices are nibbles
    outline_only = random_image(lut_size=40)
    outline_only.outline_indices[:] = 39
    assert layouts.unsupported_reason(outline_only, "packed") is None
    tiny = random_image(width=3, height=3, lut_size=3)  # quarter of 2 texels
    assert "quarter" in layouts.unsupported_reason(tiny, "paper")
    with pytest.raises(ValueError, match="unknown texture layout"):
        layouts.pack(tiny, "mosaic")


@pytest.mark.parametrize("layout", layouts.LAYOUTS)
@pytest.mark.parametrize("outline", [True, False])
def test_layout_bytes_count_the_packed_textures(layout, outline):
    image = random_image(outline=outline)
    textures = layouts.pack(image, layout)
    assert layouts.layout_bytes(layout, 9, 7, len(image.lut), has_outline=outline) == textures.nbytes()
    assert [s.name for s in textures.specs] == list(textures.textures)


def test_bytes_per_texel_of_each_layout():
    per_texel = {name: layouts.layout_bytes(name, 256, 256, 0) / 256**2 for name in layouts.LAYOUTS}
    assert per_texel == {"separate": 10, "paper": 12, "packed": 8}
    assert layouts.layout_bytes("separate", 256, 256, 0, field_bits=16) / 256**2 == 16


def test_unpack_rejects_textures_that_disagree():
    textures = layouts.pack(random_image(), "packed")
    broken = dataclasses.replace(textures, textures={**textures.textures,
                                                     "mcdf_outline": textures.textures["mcdf_outline"][:3]})
    with pytest.raises(ValueError, match="mcdf_outline"):
        layouts.unpack(broken)
    missing = dataclasses.replace(textures, textures={"mcdf_fields": textures.textures["mcdf_fields"]})
    with pytest.raises(ValueError, match="missing textures"):
        layouts.unpack(missing)


def test_an_encoded_sprite_fits_every_layout():
    image = mcdf.encode(testing.smiley(128), size=48)
    for layout in layouts.LAYOUTS:
        assert layouts.unsupported_reason(image, layout) is None
        back = layouts.unpack(layouts.pack(image, layout), source_size=image.source_size, info=image.info)
        assert encode_bytes(back) == encode_bytes(image)


def test_inspect_shows_every_layout_with_its_memory(tmp_path):
    from click.testing import CliRunner

    from mcdf.cli import cli

    image = mcdf.encode(testing.smiley(128), size=48)
    many = random_image(lut_size=40, width=16, height=12)
    many.region_indices[0, 0, 0] = 30
    for img, name in ((image, "smiley"), (many, "many")):
        mcdf.write_mcdf(img, tmp_path / f"{name}.mcdf")
    result = CliRunner().invoke(cli, ["inspect", str(tmp_path / "smiley.mcdf"), "--json"])
    assert result.exit_code == 0, result.output
    import json

    facts = json.loads(result.output)
    by_name = {entry["name"]: entry for entry in facts["layouts"]}
    assert set(by_name) == set(layouts.LAYOUTS)
    for name, entry in by_name.items():
        assert entry["fits"] and entry["gpu_bytes"] == layouts.pack(image, name).nbytes()
    assert facts["source_raster_bytes"] == 4 * 128 * 128
    assert [t["sampler"] for t in by_name["paper"]["textures"]] == ["mcdf_outline", "mcdf_fields", "mcdf_indices"]

    text = CliRunner().invoke(cli, ["inspect", str(tmp_path / "many.mcdf")]).output
    assert "mcdf 1.1" in text and "outline index (oIDX)" in text
    assert "packed    does not fit: the packed layout holds region indices 0-15" in text
    assert f"paper     {layouts.layout_bytes('paper', 16, 12, 40):>9} bytes (12.0 per texel" in text
