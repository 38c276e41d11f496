"""DF, SDF and RelSDF values at known distances (paper 3.1-3.2, eq. 1-2)."""

import numpy as np
import pytest

from mcdf.plugins.field_metrics import df_field, relsdf_field, sdf_field
from mcdf.plugins.outline import extract_outline
from mcdf.stages import FlatImage

PALETTE = np.array([[255, 255, 255, 255], [0, 0, 0, 255]], np.uint8)


def band(width: int, left: int = 100, size: int = 300):
    """A vertical black line ``width`` pixels wide on white, no antialiasing."""
    labels = np.zeros((400, size), np.int32)
    labels[:, left : left + width] = 1
    return extract_outline(FlatImage(labels, PALETTE))


def expected_relsdf(f, w, b=2.0, r=10.0):
    with np.errstate(divide="ignore"):
        return np.clip(0.5 - np.log(np.asarray(f, float) / w) / (np.log(b) * r), 0, 1)


def test_relsdf_is_one_at_centre_half_at_edge_zero_far_away():
    outline = band(9)  # columns 100..108, centre 104, half width 4.5
    n = relsdf_field(outline)[200]
    assert n[104] == pytest.approx(1.0)
    # pixel centres straddle the edge at x = 108.5 (f = 4 and 5, w = 4.5)
    assert n[108] == pytest.approx(expected_relsdf(4, 4.5), abs=1e-5)
    assert n[109] == pytest.approx(expected_relsdf(5, 4.5), abs=1e-5)
    assert n[108] > 0.5 > n[109]
    # f = 32 w: n = 0 exactly (b^(r/2) = 32)
    assert n[104 + 144] == pytest.approx(0.0, abs=1e-6)
    columns = np.arange(105, 240)
    assert n[columns] == pytest.approx(expected_relsdf(columns - 104, 4.5), abs=1e-5)


def test_relsdf_keeps_relative_thickness():
    """Lines of half width 2.5 and 7.5 both reach n = 0.5 at their own edge and scale alike."""
    thin, thick = relsdf_field(band(5))[200], relsdf_field(band(15))[200]
    # distance from centre where n crosses a cutoff c is w * b^(r (0.5 - c)): proportional to w
    for cutoff in (0.35, 0.5, 0.65):
        f_thin = np.interp(cutoff, thin[102:160][::-1], np.arange(0, 58)[::-1])
        f_thick = np.interp(cutoff, thick[107:200][::-1], np.arange(0, 93)[::-1])
        assert f_thick / f_thin == pytest.approx(3.0, rel=0.08), cutoff


def test_relsdf_parameters_b_and_r():
    n = relsdf_field(band(9), base=3.0, rate=6.0)[200]
    columns = np.arange(105, 160)
    assert n[columns] == pytest.approx(expected_relsdf(columns - 104, 4.5, b=3.0, r=6.0), abs=1e-5)


def test_sdf_is_linear_in_signed_distance():
    n = sdf_field(band(9), spread=8.0)[200]
    # inside pixel 108 is 0.5 px from the edge, outside pixel 109 is 0.5 px away
    assert n[108] == pytest.approx(0.5 + 0.5 / 16)
    assert n[109] == pytest.approx(0.5 - 0.5 / 16)
    assert n[104] == pytest.approx(0.5 + 4.5 / 16)
    assert n[130] == 0.0


def test_df_measures_distance_from_line_centre():
    n = df_field(band(9), spread=8.0)[200]
    assert n[104] == pytest.approx(1.0)
    assert n[112] == pytest.approx(0.5)  # f = 8 = spread
    assert n[120] == pytest.approx(0.0)


def test_empty_outline_gives_zero_fields():
    labels = np.zeros((16, 16), np.int32)
    outline = extract_outline(FlatImage(labels, PALETTE[:1]))
    assert not outline.mask.any()
    assert relsdf_field(outline).max() == 0.0
    assert df_field(outline, spread=4).max() == 0.0
    assert sdf_field(outline, spread=4).max() == 0.0
