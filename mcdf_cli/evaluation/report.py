"""Writing an evaluation's results: tables as files, run facts, the HTML report, the contact sheet."""

from __future__ import annotations

import base64
import html
import io
import json
import math
from dataclasses import asdict
from pathlib import Path

import numpy as np

from mcdf.atomic import atomic_write_bytes
from mcdf.evaluation.protocol import METRIC_NAMES
from mcdf.evaluation.runner import EvalResult
from mcdf.evaluation.tables import Table, column_name, fmt, table_csv, table_json, table_markdown


# ------------------------------------------------------------------------ outputs


def write_outputs(result: EvalResult, out: Path) -> list[Path]:
    """Write every table as OUT/tableN.{md,csv,json}, OUT/results.md, OUT/run.json, and the
    report (OUT/report.html, OUT/contact-sheet.png) when the config makes tiles. Atomic."""
    out = Path(out)
    written = []

    def put(name: str, data: bytes | str):
        path = out / name
        atomic_write_bytes(path, data.encode() if isinstance(data, str) else data)
        written.append(path)

    for key, table in result.tables.items():
        put(f"{key}.md", table_markdown(table))
        put(f"{key}.csv", table_csv(table))
        put(f"{key}.json", table_json(table))
    put("results.md", results_markdown(result))
    put("run.json", json.dumps(run_facts(result), indent=1, allow_nan=False) + "\n")
    if result.config.report:
        put("report.html", report_html(result))
        put("contact-sheet.png", contact_sheet(result))
    return written


def run_facts(result: EvalResult) -> dict:
    config = asdict(result.config)
    config["df_cutoff_used"] = {str(s): result.config.df_cutoff_for(s)
                                for s in (result.config.field_size, result.config.small_field_size)}
    return {
        "run": result.run, "config": config, "skipped_metrics": result.skipped_metrics,
        "failed": [{"image": i["path"], "error": i["error"]} for i in result.failed],
        "items": [{"image": i["image"], "kind": i["kind"], "wall_s": round(i["wall_s"], 3),
                   "cpu_s": round(i["cpu_s"], 3), "warnings": i["warnings"],
                   "facts": _jsonable(i.get("facts", {}))} for i in result.items],
    }


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.integer, np.floating)):
        return value.item()
    return value


def run_summary(result: EvalResult) -> str:
    r = result.run
    load = (f"load average (1 min) {r['load_start'][0]} at the start, {r['load_end'][0]} at the end, "
            f"mean {r['load_mean_1min']}, max {r['load_max_1min']}" if r.get("load_start") else "load average unknown")
    return (f"{r['images']} images in {r['wall_s']:.1f} s on {r['jobs']} worker processes "
            f"({r['cpu_count']} cores; {r['cpu_s']:.0f} s of worker CPU); {load}; {r['failed']} failed.")


def results_markdown(result: EvalResult) -> str:
    parts = ["# mcdf eval: the paper's Tables 1-3", "", run_summary(result), ""]
    for item in result.failed:
        parts.append(f"- failed: {item['path']}: {item['error']}")
    parts += [""] + [table_markdown(t) for t in result.tables.values()]
    return "\n".join(parts).rstrip() + "\n"


# ------------------------------------------------------------------------- report


def _uri(png: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def _caption(table: Table | None, key: str, image: str) -> str:
    if table is None:
        return ""
    try:
        vals = table.row(key).values.get(image, {})
    except StopIteration:
        return ""
    return " · ".join(f"{METRIC_NAMES.get(m, m)} {fmt(m, vals[m])}" for m in table.metrics if m in vals)


def _table_html(table: Table) -> str:
    grouped = any(table.groups)
    head = (["test"] if grouped else []) + ["method", "setting"] + [column_name(table, m) for m in table.metrics] + ["n"]
    best = {}
    for group in table.groups:
        rows = [r for r in table.rows if r.group == group]
        for m in table.metrics:
            vals = [(r.mean(m), r.key) for r in rows if math.isfinite(r.mean(m))]
            if vals:
                best[(group, m)] = (max if table.higher_is_better.get(m, True) else min)(vals)[1]
    out = [f"<h3>{html.escape(table.title)}</h3>", f"<p class=cap>{html.escape(table.caption)}</p>", "<table>",
           "<tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in head) + "</tr>"]
    for r in table.rows:
        cells = ([r.group] if grouped else []) + [r.method, r.setting]
        tds = "".join(f"<td>{html.escape(c)}</td>" for c in cells)
        for m in table.metrics:
            text = html.escape(fmt(m, r.mean(m)) + ("†" if r.non_finite(m) else ""))
            tds += f"<td class=num>{'<b>' + text + '</b>' if best.get((r.group, m)) == r.key else text}</td>"
        out.append(f"<tr>{tds}<td class=num>{r.n()}</td></tr>")
    out.append("</table>")
    return "\n".join(out)


def _figure(png: bytes | None, label: str, caption: str = "", *, zoom: bool = False, width: int = 128) -> str:
    if png is None:
        return f"<figure class=empty style='width:{width}px'></figure>"
    cls = " class=px" if zoom else ""
    return (f"<figure style='width:{width}px'><img{cls} width={width} height={width} src='{_uri(png)}' "
            f"alt='{html.escape(label)}'><figcaption><b>{html.escape(label)}</b>"
            + (f"<br>{html.escape(caption)}" if caption else "") + "</figcaption></figure>")


def report_html(result: EvalResult) -> str:
    """A static, self-contained HTML page: the tables, then per image its input, the renders of
    every method, zoomed crops and FLIP error maps (magma: black no error, yellow-white most)."""
    cfg = result.config
    w = cfg.thumb
    t = result.tables
    css = """
body{font:14px/1.4 'DejaVu Sans',sans-serif;margin:16px;color:#222;background:#fafafa}
h1{font-size:22px;margin:0 0 4px} h2{margin:28px 0 6px;border-bottom:2px solid #ccc}
h3{margin:14px 0 4px;font-size:15px} .cap{color:#555;max-width:1100px;margin:2px 0 6px}
table{border-collapse:collapse;margin:4px 0 10px;background:#fff}
td,th{border:1px solid #ccc;padding:3px 7px;font-size:13px} th{background:#eee} td.num{text-align:right}
.skip{color:#a33;margin:2px 0 8px;font-size:12px}
.item{background:#fff;border:1px solid #ddd;margin:10px 0;padding:6px 8px}
.blocks{display:flex;flex-wrap:wrap;gap:14px}
.block h4{margin:2px 0;font-size:12px;color:#444} .grid{display:flex;flex-wrap:wrap;gap:4px}
figure{margin:0;font-size:10px;color:#333} figure img{display:block;border:1px solid #bbb;background:#fff}
img.px{image-rendering:pixelated} figure.empty{height:1px}
figcaption{line-height:1.25;margin-top:1px;word-break:break-word}
"""
    body = ["<h1>mcdf eval: the paper's Tables 1-3, reproduced</h1>",
            f"<p class=cap>{html.escape(run_summary(result))}</p>"]
    for item in result.failed:
        body.append(f"<p class=skip>failed: {html.escape(item['path'])}: {html.escape(item['error'])}</p>")
    body.append("<h2>Tables</h2>")
    body += [f"<p class=skip>{html.escape(METRIC_NAMES.get(n, n))}: skipped in every table ({html.escape(why)})</p>"
             for n, why in result.skipped_metrics.items()]
    body += [_table_html(x) for x in t.values()]
    lines = [i for i in result.items if i["kind"] == "lines" and not i["error"]]
    colour = [i for i in result.items if i["kind"] == "colour" and not i["error"]]
    if lines:
        body.append("<h2>Line art (Tables 1 and 2)</h2><p class=cap>Per image: full renders (top), "
                    f"zoomed crops of {w // 2}x{w // 2} input pixels shown at 2x (middle) and FLIP error maps "
                    "against the input (bottom).</p>")
        for item in lines:
            body.append(_lines_html(item, result))
    if colour:
        body.append("<h2>Colour (Table 3)</h2><p class=cap>Per image: the SVG and each method at "
                    f"{min(cfg.zooms)}x (whole image, with FLIP error maps against the SVG), and a {w}x{w} crop at "
                    f"{max(cfg.zooms)}x from the most detailed window, with its FLIP map.</p>")
        for item in colour:
            body.append(_colour_html(item, result))
    return ("<!doctype html>\n<html lang=en><head><meta charset=utf-8><title>mcdf eval report</title>"
            f"<style>{css}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n")


def _line_blocks(result: EvalResult) -> list[tuple[str, str, list[tuple[str, str]]]]:
    """(table key, heading, [(row key, label)]) of the line-art rows present."""
    blocks = []
    for key, prefix in (("table1", ""), ("table2", "thin-"), ("table2", "small-")):
        table = result.tables.get(key)
        if table is None:
            continue
        rows = [r for r in table.rows if r.key.startswith(prefix)]
        if rows:
            head = ("Table 1: " + rows[0].setting.split(",")[0] + ", cutoff 0.5") if key == "table1" else \
                f"Table 2: {rows[0].group}"
            blocks.append((key, head, [(r.key, f"{r.method} {r.setting.split('fields, ')[-1].split(' (')[0]}")
                                      for r in rows]))
    return blocks


def _lines_html(item: dict, result: EvalResult) -> str:
    tiles, img = item["tiles"], item["image"]
    parts = [f"<div class=item><h3>{html.escape(img)}</h3><div class=blocks>",
             "<div class=block><h4>input</h4><div class=grid style='flex-direction:column'>",
             _figure(tiles.get("input"), "input"), _figure(tiles.get("input-crop"), "input, crop", zoom=True),
             "</div></div>"]
    for table_key, head, rows in _line_blocks(result):
        table = result.tables[table_key]
        cols = []
        for key, label in rows:
            name = f"{table_key}/{key}"
            cols.append("<div class=grid style='flex-direction:column'>"
                        + _figure(tiles.get(name), label, _caption(table, key, img))
                        + _figure(tiles.get(name + "-crop"), f"{label}, crop", zoom=True)
                        + _figure(tiles.get(name + "-flip"), f"{label}, FLIP") + "</div>")
        parts.append(f"<div class=block><h4>{html.escape(head)}</h4><div class=grid>{''.join(cols)}</div></div>")
    parts.append("</div></div>")
    return "".join(parts)


def _colour_html(item: dict, result: EvalResult) -> str:
    cfg, tiles, img = result.config, item["tiles"], item["image"]
    table = result.tables.get("table3")
    zmin, zmax = min(cfg.zooms), max(cfg.zooms)
    names = (("raster", f"raster {cfg.input_size}"), ("mcdf", "RelSDF + RegSDF"), ("budget", "equal-bytes raster"))
    full = [_figure(tiles.get("truth"), f"SVG at {zmin}x")]
    full += [_figure(tiles.get(f"table3/{zmin}x-{n}"), label, _caption(table, f"{zmin}x-{n}", img)) for n, label in names]
    full_flip = ["<figure class=empty style='width:128px'></figure>"]
    full_flip += [_figure(tiles.get(f"table3/{zmin}x-{n}-flip"), f"{label}, FLIP") for n, label in names]
    zoom = [_figure(tiles.get("truth-zoom"), f"SVG at {zmax}x", zoom=True)]
    zoom += [_figure(tiles.get(f"table3/{zmax}x-{n}-zoom"), f"{label} {zmax}x", _caption(table, f"{zmax}x-{n}", img),
                     zoom=True) for n, label in names]
    zoom_flip = ["<figure class=empty style='width:128px'></figure>"]
    zoom_flip += [_figure(tiles.get(f"table3/{zmax}x-{n}-zoomflip"), f"{label} {zmax}x, FLIP") for n, label in names]
    cut = item["facts"].get("cutoff")
    cut = f"{cut:.3f}" if isinstance(cut, float) else cut
    return (f"<div class=item><h3>{html.escape(img)}</h3><div class=blocks>"
            f"<div class=block><h4>{zmin}x, whole image (mcdf cutoff {cut})</h4><div class=grid>{''.join(full)}</div>"
            f"<div class=grid>{''.join(full_flip)}</div></div>"
            f"<div class=block><h4>{zmax}x crop</h4><div class=grid>{''.join(zoom)}</div>"
            f"<div class=grid>{''.join(zoom_flip)}</div></div></div></div>")


def contact_sheet(result: EvalResult, *, per_kind: int = 6) -> bytes:
    """A PNG: for up to ``per_kind`` images of each kind (evenly spread), a labelled row of tiles.

    Line art: input, then each method's render, with the input's zoomed crop and the
    methods' crops in a second row. Colour: the SVG and each method at the lowest zoom, and
    the crops at the highest zoom with their FLIP maps.
    """
    from PIL import Image, ImageDraw, ImageFont

    cfg = result.config
    side = cfg.thumb
    label_h = 14
    try:
        font = ImageFont.load_default(size=11)
    except TypeError:
        font = ImageFont.load_default()

    def pick(kind):
        items = [i for i in result.items if i["kind"] == kind and not i["error"] and i["tiles"]]
        if len(items) <= per_kind:
            return items
        idx = np.linspace(0, len(items) - 1, per_kind).round().astype(int)
        return [items[i] for i in dict.fromkeys(idx)]

    rows: list[list[tuple[bytes | None, str]]] = []
    line_cols = [(f"{tk}/{key}", label) for tk, _, keys in _line_blocks(result) for key, label in keys]
    for item in pick("lines"):
        t = item["tiles"]
        rows.append([(t.get("input"), f"{item['image']} input")] + [(t.get(k), lab) for k, lab in line_cols])
        rows.append([(t.get("input-crop"), "crop x2")] + [(t.get(k + "-crop"), lab) for k, lab in line_cols])
    zmin, zmax = min(cfg.zooms), max(cfg.zooms)
    names = (("raster", f"raster {cfg.input_size}"), ("mcdf", "RelSDF+RegSDF"), ("budget", "equal bytes"))
    for item in pick("colour"):
        t = item["tiles"]
        rows.append([(t.get("truth"), f"{item['image']} SVG {zmin}x")]
                    + [(t.get(f"table3/{zmin}x-{n}"), f"{lab} {zmin}x") for n, lab in names]
                    + [(t.get("truth-zoom"), f"SVG {zmax}x crop")]
                    + [(t.get(f"table3/{zmax}x-{n}-zoom"), f"{lab} {zmax}x") for n, lab in names]
                    + [(t.get(f"table3/{zmax}x-{n}-zoomflip"), f"FLIP {n}") for n, _ in names[:2]])
    if not rows:
        rows = [[(None, "no images")]]
    cols = max(len(r) for r in rows)
    sheet = Image.new("RGB", (cols * (side + 4) + 4, len(rows) * (side + label_h + 4) + 4), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    for i, row in enumerate(rows):
        for j, (png, label) in enumerate(row):
            x, y = 4 + j * (side + 4), 4 + i * (side + label_h + 4)
            draw.text((x + 1, y), label[:24], fill=(170, 0, 0), font=font)
            if png is None:
                continue
            tile = Image.open(io.BytesIO(png)).convert("RGB")
            if tile.width != side or tile.height != side:
                k = side / max(tile.width, tile.height)
                resample = Image.NEAREST if k > 1 else Image.LANCZOS
                tile = tile.resize((max(1, round(tile.width * k)), max(1, round(tile.height * k))), resample)
            sheet.paste(tile, (x, y + label_h))
            draw.rectangle([x - 1, y + label_h - 1, x + tile.width, y + label_h + tile.height], outline=(180, 180, 180))
    buf = io.BytesIO()
    sheet.save(buf, format="PNG", optimize=True)
    return buf.getvalue()
