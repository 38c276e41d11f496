"""mcdf.evaluation: metrics, the tables' structure and values, and their Markdown, CSV and JSON files."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import mcdf
from mcdf import evaluation, testing
from mcdf.evaluation import Row, Table


def test_identical_images_give_psnr_inf_ssim_1_flip_0():
    image = testing.draw(48, [testing.disc(24, 24, 15, testing.RED), testing.line((5, 5), (40, 30), 3, testing.BLACK)],
                         background=testing.WHITE)[..., :3]
    values, error = evaluation.measure(image, image.copy(), ("psnr", "ssim", "flip"), with_map=True)
    assert values["psnr"] == math.inf
    assert values["ssim"] == 1.0
    assert values["flip"] == 0.0 and error.shape == (48, 48) and not error.any()


def test_means_leave_out_non_finite_values_and_count_them():
    assert evaluation.mean_of([math.inf, 30.0, 40.0]) == 35.0
    assert evaluation.mean_of([math.inf, math.inf]) == math.inf
    assert math.isnan(evaluation.mean_of([]))
    row = Row("sdf", "", "SDF", "s", {"a": {"psnr": math.inf}, "b": {"psnr": 20.0}})
    assert row.mean("psnr") == 20.0 and row.non_finite("psnr") == 1 and row.n() == 2


def test_flip_on_the_differences_bounding_box_equals_flip_on_the_whole_image():
    import flip_evaluator

    from mcdf.plugins.quality_metrics import flip

    reference = testing.draw(160, [testing.disc(80, 80, 50, testing.YELLOW), testing.disc(80, 80, 50, testing.BLACK, 4)],
                             background=testing.WHITE)[..., :3]
    test = reference.copy()
    test[60:75, 90:120] = (40, 90, 200)  # a local difference: FLIP's filters reach only a few pixels
    whole, mean, _ = flip_evaluator.evaluate(reference / np.float32(255), test / np.float32(255), "LDR",
                                             applyMagma=False)
    cropped = evaluation.flip_map(reference, test)
    assert np.array_equal(cropped, whole[..., 0])
    assert cropped.mean(dtype=np.float64) == pytest.approx(flip(reference, test), rel=1e-4)
    assert cropped.mean(dtype=np.float64) == pytest.approx(mean, rel=1e-4)


def test_render_region_equals_the_full_render(smiley):
    image = mcdf.encode(smiley, size=32)
    full = mcdf.render(image, width=256, height=256, background=testing.WHITE)  # 8 pixels per texel
    for box in ((0, 0, 64, 64), (100, 37, 90, 80), (200, 190, 56, 66)):
        x, y, w, h = box
        part = evaluation.render_region(image, 256, 256, box, background=testing.WHITE)
        assert np.array_equal(part, full[y : y + h, x : x + w]), box
    # not an even number of pixels per texel: the whole image is rendered and cropped
    odd = mcdf.render(image, width=96, height=96, background=testing.WHITE)
    assert np.array_equal(evaluation.render_region(image, 96, 96, (10, 20, 30, 40), background=testing.WHITE),
                          odd[20:60, 10:40])


def test_detail_windows_are_the_most_detailed_and_do_not_overlap():
    image = np.full((128, 128, 3), 255, np.uint8)
    image[80:120, 10:50] = 0  # one black square: its edges are the only detail
    windows = evaluation.detail_windows(image, 48, 3)
    assert len(windows) == 3 and all(s == 48 for *_, s in windows)
    x, y, s = windows[0]
    assert x <= 10 and x + s >= 50 and y <= 80 and y + s >= 120  # the whole square in the first
    for i, (ax, ay, _) in enumerate(windows):
        for bx, by, _ in windows[i + 1 :]:
            assert abs(ax - bx) >= 48 or abs(ay - by) >= 48
    assert evaluation.detail_windows(image[:20, :30], 48, 2) == [(0, 0, 20)]  # smaller than a window


def test_df_cutoff_default_and_overrides():
    assert evaluation.df_default_cutoff(256) == 0.57
    assert evaluation.df_default_cutoff(128) == 0.785
    config = evaluation.EvalConfig()
    assert config.df_cutoff_for(256) == 0.57
    assert evaluation.EvalConfig(df_cutoff=0.6).df_cutoff_for(128) == 0.6
    both = evaluation.EvalConfig(df_cutoff=0.6, df_cutoffs=((128, 0.8),))
    assert both.df_cutoff_for(128) == 0.8 and both.df_cutoff_for(256) == 0.6


def test_tables_have_the_papers_rows_and_sane_values(small_run, data):
    result, _, _ = small_run
    assert not result.failed
    assert list(result.tables) == ["table1", "table2", "table3"]
    t1, t2, t3 = (result.tables[k] for k in ("table1", "table2", "table3"))
    assert [r.method for r in t1.rows] == ["DF", "SDF", "RelSDF"]
    assert [r.key for r in t2.rows] == ["thin-df", "thin-sdf", "thin-relsdf", "small-df", "small-sdf", "small-relsdf"]
    assert t2.groups == ["cutoff above 0.5", "24x24 fields, cutoff 0.5"]
    assert "cutoff 0.75" in t2.row("thin-df").setting and "cutoff 0.515" in t2.row("thin-sdf").setting
    assert "cutoff 0.65" in t2.row("thin-relsdf").setting
    assert [r.key for r in t3.rows] == ["2x-raster", "2x-mcdf", "2x-budget", "4x-raster", "4x-mcdf", "4x-budget"]
    assert t3.row("2x-budget").method == "raster 83x83 (equal bytes)"  # sqrt(3 * 48 * 48)
    assert set(t1.images) == {"ring", "zigzag"} and set(t3.images) == {"face", "flag"}
    for table in (t1, t2, t3):
        assert table.metrics == [m for m in ("lpips", "psnr", "ssim", "flip") if m not in table.skipped]
        for row in table.rows:
            assert row.n() == 2
            for values in row.values.values():
                assert 0 < values["psnr"] and -1 <= values["ssim"] <= 1 and 0 <= values["flip"] <= 1
    # drawn at the edge (0.5; DF: its fixed stand-in), lines come back close to the input
    assert t1.row("sdf").mean("ssim") > 0.9 and t1.row("relsdf").mean("ssim") > 0.9
    # mcdf draws the magnified SVG better than a raster of the same bytes
    assert t3.row("2x-mcdf").mean("flip") < t3.row("2x-budget").mean("flip")


def test_lpips_is_listed_as_skipped_with_the_reason_when_unavailable(small_run):
    from mcdf.plugins.quality_metrics import lpips_problem

    result, _, _ = small_run
    problem = lpips_problem()
    if problem is None:
        pytest.skip("lpips, PyTorch and the weights are installed here")
    assert result.skipped_metrics == {"lpips": problem}
    for table in result.tables.values():
        assert "lpips" not in table.metrics and table.skipped["lpips"] == problem


def test_outputs_round_trip_through_json_and_csv(small_run):
    result, out, written = small_run
    names = {p.name for p in written}
    for key in ("table1", "table2", "table3"):
        assert {f"{key}.md", f"{key}.csv", f"{key}.json"} <= names
    assert {"results.md", "run.json", "report.html", "contact-sheet.png"} <= names
    assert not list(out.glob(".*.tmp"))  # atomic writes leave no temporaries
    for key, table in result.tables.items():
        back = evaluation.read_table_json((out / f"{key}.json").read_text())
        assert [r.key for r in back.rows] == [r.key for r in table.rows]
        for a, b in zip(table.rows, back.rows):
            assert a.values == b.values and a.method == b.method and a.group == b.group
        from_csv = evaluation.read_table_csv((out / f"{key}.csv").read_text())
        for row in table.rows:
            cells = from_csv[(row.method, row.group)]
            assert cells.pop("mean") == {m: pytest.approx(row.mean(m)) for m in table.metrics}
            assert cells == row.values
    facts = json.loads((out / "run.json").read_text())
    assert facts["run"]["images"] == 4 and facts["run"]["jobs"] == 2 and facts["run"]["wall_s"] > 0
    assert facts["config"]["df_cutoff_used"] == {"48": evaluation.df_default_cutoff(48),
                                                 "24": evaluation.df_default_cutoff(24)}


def _markdown_tables(text: str) -> list[list[str]]:
    blocks, current = [], []
    for line in text.splitlines():
        if line.startswith("|"):
            current.append(line)
        elif current:
            blocks.append(current)
            current = []
    return blocks + ([current] if current else [])


def test_markdown_tables_are_well_formed(small_run):
    result, out, _ = small_run
    for key, table in result.tables.items():
        text = (out / f"{key}.md").read_text()
        assert text.startswith(f"## {table.title}")
        blocks = _markdown_tables(text)
        assert len(blocks) == 1 + len(table.groups)  # the means, then per image per group
        for block in blocks:
            widths = {line.count("|") for line in block}
            assert len(widths) == 1, block  # every line has the header's cells
            assert set(block[1].replace("|", "")) == {"-"}
        means = blocks[0]
        assert len(means) == 2 + len(table.rows)
        assert means[0].count("|") - 1 == (1 if any(table.groups) else 0) + 2 + len(table.metrics) + 1
        for block in blocks[1:]:
            assert len(block) == 2 + len(table.images)


def test_non_finite_values_survive_every_format():
    table = Table("table1", "T", "c", ["psnr", "ssim"], {"psnr": True, "ssim": True},
                  [Row("sdf", "", "SDF", "s", {"a": {"psnr": math.inf, "ssim": 1.0}, "b": {"psnr": 30.0, "ssim": 0.9}})])
    text = evaluation.table_json(table)
    assert "Infinity" not in text and '"inf"' in text
    back = evaluation.read_table_json(text)
    assert back.rows[0].values["a"]["psnr"] == math.inf and back.rows[0].mean("psnr") == 30.0
    cells = evaluation.read_table_csv(evaluation.table_csv(table))[("SDF", "")]
    assert cells["a"]["psnr"] == math.inf and cells["mean"]["psnr"] == 30.0
    md = evaluation.table_markdown(table)
    assert "30.00†" in md and "| a | ∞ | 1.0000 |" in md and "1 of 2" in md
