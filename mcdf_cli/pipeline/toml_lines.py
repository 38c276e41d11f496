"""Finding the line of a key in TOML text, so config errors can point at it (tomllib gives no positions)."""

from __future__ import annotations

import re

_HEADER = re.compile(r"^\s*(\[\[?)\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")
_KEY_LINE = re.compile(r"""^\s*((?:[A-Za-z0-9_\-]+|"[^"]*"|'[^']*')(?:\s*\.\s*(?:[A-Za-z0-9_\-]+|"[^"]*"|'[^']*'))*)\s*=""")


def _split_key(text: str) -> list[str]:
    parts = re.findall(r"""[A-Za-z0-9_\-]+|"[^"]*"|'[^']*'""", text)
    return [p[1:-1] if p[:1] in "\"'" else p for p in parts]


def find_line(text: str, key: tuple, needle: str | None = None) -> int | None:
    """The 1-based line of ``key`` (a path of names and array indices) in TOML ``text``, or its table's."""
    target = [str(k) for k in key]
    table: list[str] = []
    counts: dict[tuple, int] = {}
    best = None
    lines = text.splitlines()
    for number, line in enumerate(lines, 1):
        header = _HEADER.match(line)
        if header:
            names = _split_key(header[2])
            if header[1] == "[[":
                index = counts.get(tuple(names), -1) + 1
                counts[tuple(names)] = index
                names = [*names, str(index)]
            table = names
            if table == target:
                best = best or number
            continue
        found = _KEY_LINE.match(line)
        if found:
            full = table + _split_key(found[1])
            if full == target:
                if needle:
                    for offset, later in enumerate(lines[number - 1:], number):
                        if needle in later:
                            return offset
                        if offset > number and (_HEADER.match(later) or _KEY_LINE.match(later)):
                            break
                return number
            if best is None and full == target[: len(full)] and len(full) < len(target):
                best = number  # an inline table that holds the key
    if best is None and len(key) > 1:
        return find_line(text, key[:-1])
    return best
