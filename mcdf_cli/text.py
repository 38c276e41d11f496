"""Text for the terminal: file names and messages that print under any locale.

A file name is bytes; Python decodes the ones that are not UTF-8 with lone surrogates
(``surrogateescape``), and a terminal's encoding may hold neither those nor, under a strict
locale (``LC_ALL=C`` with ``PYTHONUTF8=0``: ASCII), any non-ASCII character. Printing such a
name raised ``UnicodeEncodeError`` where the stream was strict, and printed ``?`` where it
was lenient, which names no file. :func:`display_path` shows every byte that is not text as
``\\xNN`` and every character the output cannot encode as ``\\uNNNN``, so the line always
prints and still names the file unambiguously.
"""

from __future__ import annotations

import os
import sys


def _stream_encoding(stream=None) -> str:
    """The encoding of ``stream`` (default: the stricter of stdout and stderr: ASCII if either is)."""
    streams = [stream] if stream is not None else [sys.stdout, sys.stderr]
    encodings = []
    for s in streams:
        name = getattr(s, "encoding", None) or "ascii"
        try:
            "é".encode(name)
        except (UnicodeEncodeError, LookupError):
            return "ascii"
        encodings.append(name)
    return encodings[0] if encodings else "ascii"


def display_text(text: str, *, encoding: str | None = None) -> str:
    """``text`` with lone surrogates as ``\\xNN`` and what ``encoding`` cannot hold as ``\\uNNNN``.

    Parameters
    ----------
    text : str
        Any message (it may hold file names decoded with ``surrogateescape``).
    encoding : str, optional
        The output's encoding; default that of ``sys.stdout`` and ``sys.stderr`` (ASCII if
        either is ASCII).

    Returns
    -------
    str
        Text that encodes in ``encoding`` without error, on one line if ``text`` was.
    """
    encoding = encoding or _stream_encoding()
    out = []
    for ch in text:
        code = ord(ch)
        if 0xDC80 <= code <= 0xDCFF:  # a byte surrogateescape could not decode
            out.append(f"\\x{code - 0xDC00:02x}")
            continue
        if 0xD800 <= code <= 0xDFFF:  # any other lone surrogate: not text either
            out.append(f"\\u{code:04x}")
            continue
        try:
            ch.encode(encoding)
            out.append(ch)
        except (UnicodeEncodeError, LookupError):
            out.append(f"\\u{code:04x}" if code <= 0xFFFF else f"\\U{code:08x}")
    return "".join(out)


def display_path(path, *, encoding: str | None = None) -> str:
    """A file name as it can be printed: see :func:`display_text`.

    Examples
    --------
    >>> display_path(os.fsdecode(b"sprite\\xff.png"), encoding="utf-8")
    'sprite\\\\xff.png'
    >>> display_path("été.png", encoding="ascii")
    '\\\\u00e9t\\\\u00e9.png'
    """
    return display_text(os.fsdecode(os.fspath(path)) if not isinstance(path, str) else path, encoding=encoding)
