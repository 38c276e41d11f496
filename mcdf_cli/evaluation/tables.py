"""The evaluation's tables, in Markdown, text, CSV and JSON."""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass, field


from mcdf.evaluation.metrics import mean_of
from mcdf.evaluation.protocol import METRIC_FORMATS, METRIC_NAMES


# ------------------------------------------------------------------------- tables


@dataclass
class Row:
    """A table row: a method, its setting and its value per image and metric."""

    key: str
    group: str
    method: str
    setting: str
    values: dict = field(default_factory=dict)  # image -> {metric: value}

    def mean(self, metric: str) -> float:
        return mean_of(v[metric] for v in self.values.values() if metric in v)

    def non_finite(self, metric: str) -> int:
        return sum(1 for v in self.values.values() if metric in v and not math.isfinite(v[metric]))

    def n(self) -> int:
        return len(self.values)


@dataclass
class Table:
    """One of the paper's tables as reproduced: rows of methods, columns of metrics."""

    key: str
    title: str
    caption: str
    metrics: list
    higher_is_better: dict
    rows: list
    skipped: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)

    @property
    def images(self) -> list[str]:
        seen = {}
        for row in self.rows:
            seen.update(dict.fromkeys(row.values))
        return list(seen)

    @property
    def groups(self) -> list[str]:
        return list(dict.fromkeys(row.group for row in self.rows))

    def row(self, key: str) -> Row:
        return next(r for r in self.rows if r.key == key)

    def to_dict(self) -> dict:
        return {
            "table": self.key, "title": self.title, "caption": self.caption, "metrics": list(self.metrics),
            "higher_is_better": dict(self.higher_is_better), "skipped": dict(self.skipped),
            "notes": list(self.notes), "images": self.images,
            "rows": [{"key": r.key, "group": r.group, "method": r.method, "setting": r.setting, "n": r.n(),
                      "mean": {m: _json_number(r.mean(m)) for m in self.metrics},
                      "non_finite": {m: r.non_finite(m) for m in self.metrics if r.non_finite(m)},
                      "per_image": {img: {m: _json_number(v) for m, v in vals.items()} for img, vals in r.values.items()}}
                     for r in self.rows],
        }

    @classmethod
    def from_dict(cls, data: dict) -> "Table":
        rows = [Row(r["key"], r["group"], r["method"], r["setting"],
                    {img: {m: _number(v) for m, v in vals.items()} for img, vals in r["per_image"].items()})
                for r in data["rows"]]
        return cls(data["table"], data["title"], data["caption"], list(data["metrics"]),
                   dict(data["higher_is_better"]), rows, dict(data.get("skipped", {})), list(data.get("notes", [])))


def _json_number(v: float):
    """JSON has no inf or nan: write them as the strings 'inf', '-inf', 'nan' (as ``mcdf pipeline``)."""
    return float(v) if math.isfinite(v) else str(float(v))


def _number(v) -> float:
    return float(v)  # float("inf") reads the strings back


def fmt(metric: str, value: float) -> str:
    if not math.isfinite(value):
        return "∞" if value > 0 else ("–∞" if value < 0 else "–")
    return METRIC_FORMATS.get(metric, "{:.4g}").format(value)


def column_name(table: Table, metric: str) -> str:
    arrow = "↑" if table.higher_is_better.get(metric, True) else "↓"
    return f"{METRIC_NAMES.get(metric, metric)} {arrow}"


def table_markdown(table: Table, *, per_image: bool = True) -> str:
    """The table as Markdown: means per row, then (``per_image``) one table of values per image and group."""
    grouped = any(table.groups)
    head = (["test"] if grouped else []) + ["method", "setting"] + [column_name(table, m) for m in table.metrics] + ["n"]
    lines = [f"## {table.title}", "", table.caption, ""]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    daggers = []
    for row in table.rows:
        cells = [row.group] if grouped else []
        cells += [row.method, row.setting]
        for m in table.metrics:
            text = fmt(m, row.mean(m))
            if row.non_finite(m):
                text += "†"
                daggers.append(f"{row.method} ({row.group or table.key}) {METRIC_NAMES.get(m, m)}: "
                               f"{row.non_finite(m)} of {row.n()}")
            cells.append(text)
        cells.append(str(row.n()))
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    if daggers:
        lines += ["† mean of the finite values; images identical to their reference (PSNR ∞) left out: "
                  + "; ".join(daggers) + ".", ""]
    for name, reason in table.skipped.items():
        lines += [f"{METRIC_NAMES.get(name, name)}: skipped ({reason}).", ""]
    lines += [f"{note}" for note in table.notes] + ([""] if table.notes else [])
    if per_image and table.images:
        for group in table.groups:
            rows = [r for r in table.rows if r.group == group]
            lines += [f"### Per image{': ' + group if group else ''}", ""]
            head = ["image"] + [f"{r.method} {METRIC_NAMES.get(m, m)}" for r in rows for m in table.metrics]
            lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
            for img in table.images:
                cells = [img] + [fmt(m, r.values[img][m]) if img in r.values and m in r.values[img] else "–"
                                 for r in rows for m in table.metrics]
                lines.append("| " + " | ".join(cells) + " |")
            lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def table_text(table: Table) -> str:
    """The means as an aligned plain-text table for the terminal."""
    grouped = any(table.groups)
    head = (["test"] if grouped else []) + ["method", "setting"] + [column_name(table, m) for m in table.metrics] + ["n"]
    body = [([r.group] if grouped else []) + [r.method, r.setting]
            + [fmt(m, r.mean(m)) + ("†" if r.non_finite(m) else "") for m in table.metrics] + [str(r.n())]
            for r in table.rows]
    widths = [max(len(x) for x in col) for col in zip(head, *body)]
    numeric = len(head) - len(table.metrics) - 1
    out = [table.title]

    def line(cells):
        return "  ".join(c.ljust(w) if i < numeric else c.rjust(w) for i, (c, w) in enumerate(zip(cells, widths)))

    out.append(line(head))
    out += [line(cells) for cells in body]
    if table.skipped:
        out.append("  skipped: " + ", ".join(METRIC_NAMES.get(n, n) for n in table.skipped) + " (reason below)")
    return "\n".join(out)


CSV_FIELDS = ("table", "group", "method", "setting", "image")


def table_csv(table: Table) -> str:
    """One line per row and image, and one per row with image 'mean'; inf as 'inf'."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(list(CSV_FIELDS) + list(table.metrics))
    for row in table.rows:
        base = [table.key, row.group, row.method, row.setting]
        writer.writerow(base + ["mean"] + [repr(row.mean(m)) for m in table.metrics])
        for img, vals in row.values.items():
            writer.writerow(base + [img] + [repr(float(vals[m])) if m in vals else "" for m in table.metrics])
    return buf.getvalue()


def read_table_csv(text: str) -> dict:
    """{(method, group): {image: {metric: value}}} from :func:`table_csv` text (means under 'mean')."""
    reader = csv.DictReader(io.StringIO(text))
    metrics = [f for f in reader.fieldnames if f not in CSV_FIELDS]
    out: dict = {}
    for line in reader:
        out.setdefault((line["method"], line["group"]), {})[line["image"]] = {
            m: float(line[m]) for m in metrics if line[m] != ""}
    return out


def table_json(table: Table) -> str:
    return json.dumps(table.to_dict(), indent=1, ensure_ascii=False, allow_nan=False) + "\n"


def read_table_json(text: str) -> Table:
    return Table.from_dict(json.loads(text))
