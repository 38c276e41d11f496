"""Memory and time budgets: what one item may cost, checked before the memory is allocated.

A small file can ask for a lot: a 4 KB ``.mcdf`` whose header declares an 8192x8192 source
rendered at that size, a 65535x1 PNG, a ZIP-compressed OpenEXR of constant channels. Each
place that allocates in proportion to what a file declares estimates the bytes first, from
measured costs per pixel, and refuses with one line (:class:`MemoryBudgetError`) what would
exceed the budget, instead of letting the allocation fail (a ``MemoryError`` traceback, or
the OOM killer taking a pool worker and every item queued on it).

The budget is :data:`MAX_MEMORY` bytes (1.5 GiB) unless the environment variable
``MCDF_MAX_MEMORY`` says otherwise (bytes, or with a ``K``/``M``/``G`` suffix: ``4G``), and
every function that checks takes an explicit ``max_memory`` too.
"""

from __future__ import annotations

import os
import re

from mcdf.errors import McdfError

#: Default memory budget of one item (one encode, one render, one import), in bytes.
MAX_MEMORY = 3 << 29  # 1.5 GiB
#: Environment variable that overrides :data:`MAX_MEMORY`.
MAX_MEMORY_ENV = "MCDF_MAX_MEMORY"
#: Wall-clock seconds one SVG rasterisation may take (a child process, killed past this).
MAX_SVG_SECONDS = 30.0

#: Peak bytes the encoder needs per input pixel (measured: 490 MiB over the baseline for a
#: 2048x2048 input is about 120; rounded up for the allocator's slack).
ENCODE_BYTES_PER_PIXEL = 128
#: Peak bytes the encoder needs per texel of the fields it writes (channels in float64 while
#: they are resampled and quantised).
ENCODE_BYTES_PER_TEXEL = 160
#: Peak bytes the CPU renderer needs per output pixel (measured: 143 at 2048x2048, 125 at
#: 3000x3000 over the process's baseline; the GL renderer needs less, the same check holds).
RENDER_BYTES_PER_PIXEL = 144
#: Peak bytes of an OpenEXR import per texel: 9 channels of 4 bytes as the library decodes
#: them, the float64 conversion of one channel at a time, and the image's own samples.
EXR_BYTES_PER_TEXEL = 72


class MemoryBudgetError(McdfError, ValueError):
    """Something would need more memory than the budget allows (refused before allocating)."""


def max_memory(value: int | None = None) -> int:
    """The budget in bytes: ``value`` if given, else ``MCDF_MAX_MEMORY``, else :data:`MAX_MEMORY`.

    Raises
    ------
    ValueError
        ``value`` is not a positive integer, or the environment variable is malformed.
    """
    if value is not None:
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"max_memory must be a positive number of bytes, got {value!r}")
        return value
    text = os.environ.get(MAX_MEMORY_ENV, "").strip()
    if not text:
        return MAX_MEMORY
    return parse_bytes(text, name=MAX_MEMORY_ENV)


def parse_bytes(text: str, *, name: str = "size") -> int:
    """``'1536M'``, ``'4G'``, ``'2000000'`` as bytes (K, M, G are powers of 1024); ValueError otherwise."""
    found = re.fullmatch(r"\s*(\d+(?:\.\d+)?)\s*([KMGT]i?B?|B)?\s*", text, re.IGNORECASE)
    if not found:
        raise ValueError(f"{name} must be a number of bytes such as 1536M or 4G, got {text!r}")
    scale = {"": 1, "B": 1, "K": 1 << 10, "M": 1 << 20, "G": 1 << 30, "T": 1 << 40}[(found[2] or "")[:1].upper()]
    value = int(float(found[1]) * scale)
    if value < 1:
        raise ValueError(f"{name} must be at least 1 byte, got {text!r}")
    return value


def format_bytes(n: float) -> str:
    """``1.5 GiB``, ``640 MiB``, ``12 KiB``: sizes as the messages print them."""
    for unit, size in (("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{int(n)} bytes"


def check(where, needed: float, what: str, budget: int | None = None) -> None:
    """Refuse ``what`` (``'rendering 8192x8192'``) when it needs more than the budget.

    Raises
    ------
    MemoryBudgetError
        One line: ``WHERE: WHAT needs about N GiB, over the memory budget of M GiB (...)``.
    """
    limit = max_memory(budget)
    if needed > limit:
        prefix = f"{where}: " if where is not None and str(where) else ""
        raise MemoryBudgetError(f"{prefix}{what} needs about {format_bytes(needed)}, over the memory budget of "
                                f"{format_bytes(limit)} (max_memory, or {MAX_MEMORY_ENV}=BYTES)")


def encode_bytes(width: int, height: int, size: int | None = None) -> int:
    """Estimated peak bytes of encoding a ``width`` x ``height`` input (fields of longest side ``size``).

    Linear in the pixels (and texels): no stage works on more than the image's own extent
    (the colouring's neighbourhood search, once a (2 reach + 1)^2 square whatever the image's
    shape, is clipped to it, so a 65535x1 strip costs what its pixels cost).
    """
    texels = 0
    if size:
        long = max(width, height, 1)
        texels = max(1, round(width * size / long)) * max(1, round(height * size / long))
    return ENCODE_BYTES_PER_PIXEL * width * height + ENCODE_BYTES_PER_TEXEL * texels
