"""What every command shares: the one-line error, batches of inputs, output checks, effect options.

Nothing here imports numpy or the encoder: commands import those only when they run.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from pathlib import Path

import click

from mcdf.errors import McdfError
from mcdf.text import display_text

CONTEXT = {"help_option_names": ["-h", "--help"], "max_content_width": 100}


def echo(message: str = "", *, err: bool = False) -> None:
    """Print one line that holds file names, under any locale (names that are not text print as ``\\xNN``)."""
    click.echo(display_text(str(message)), err=err)


class UserError(click.ClickException):
    """A one-line error with exit status 2."""

    exit_code = 2

    def show(self, file=None):
        echo(f"mcdf: error: {self.format_message()}", err=True)


@dataclass(frozen=True)
class Frame:
    """One frame of an animated input: shown as ``PATH[k]``, its output named ``NAME`` (``STEM-k``)."""

    path: Path
    index: int
    name: str

    def __str__(self) -> str:
        return f"{self.path}[{self.index}]"


class StageProgress:
    """One updating line on a terminal's stderr naming the step an encode is at, once it has run 2 s.

    Call it with each step's name (``mcdf.encode(..., progress=...)``); :meth:`done` clears
    the line. Nothing is shown when stderr is not a terminal, or for encodes that finish sooner.
    """

    DELAY_S = 2.0

    def __init__(self, label: str, *, stream=None):
        import time

        self.stream = stream or sys.stderr
        self.label, self.start, self.shown, self._clock = label, time.perf_counter(), False, time.perf_counter
        self.enabled = bool(getattr(self.stream, "isatty", lambda: False)())

    def __call__(self, step: str) -> None:
        elapsed = self._clock() - self.start
        if self.enabled and elapsed >= self.DELAY_S:
            self.stream.write(f"\r\x1b[K{display_text(self.label)}: {step} ({elapsed:.0f} s)")
            self.stream.flush()
            self.shown = True

    def done(self) -> None:
        if self.shown:
            self.stream.write("\r\x1b[K")
            self.stream.flush()
            self.shown = False


def item_name(item) -> str:
    """The name an input's output gets: a file's stem, a frame's ``STEM-k``."""
    return item.name if isinstance(item, Frame) else Path(item).stem


def batch_targets(inputs, output: Path, suffix: str, *, is_target=None) -> tuple[bool, list[Path]]:
    """Where each input's output goes, checked before any work.

    With several inputs (or an output ending in a slash, or an existing folder) ``output``
    is a folder and each target is ``output/STEM{suffix}``. ``is_target(folder)`` says an
    existing folder is itself an output to replace (an export folder), not a batch folder.

    Raises
    ------
    UserError
        Several inputs and an output that is a file (or is named like one), two inputs
        that would write the same target, or a target that is one of the inputs.
    """
    existing_folder = output.is_dir() and not (is_target and is_target(output))
    batch = len(inputs) > 1 or existing_folder or str(output).endswith(("/", "\\", os.sep))
    if batch and output.exists() and not output.is_dir():
        raise UserError(f"{output}: several inputs need an output folder")
    if len(inputs) > 1 and not output.exists() and output.suffix and not str(output).endswith(("/", os.sep)):
        raise UserError(f"{output}: {len(inputs)} inputs need an output folder, not one file "
                        f"(end the folder's name with / to make it)")
    targets = [output / f"{item_name(path)}{suffix}" if batch else output for path in inputs]
    sources = {_identity(p.path if isinstance(p, Frame) else p): p for p in inputs}
    seen: dict[Path, Path] = {}
    for path, target in zip(inputs, targets):
        if target in seen:
            raise UserError(f"{seen[target]} and {path} would both write {target}; give them different "
                            "names or run them separately")
        seen[target] = path
        same = sources.get(_identity(target))
        if same is not None:
            raise UserError(f"{target}: the output would overwrite the input {same}")
    return batch, targets


def _identity(path) -> tuple | str:
    """The file a path names (device and inode where it exists, else its absolute path)."""
    try:
        st = os.stat(path)
        return (st.st_dev, st.st_ino)
    except OSError:
        return os.path.abspath(path)


def run_batch(inputs, output: Path, suffix: str, work, *, is_target=None) -> None:
    """Run ``work(input, target)`` per input; one input's failure is reported and the rest go on.

    Targets are chosen and checked first (:func:`batch_targets`), so a batch that would
    overwrite an input or one of its own outputs does nothing. Exit status 2 when the only
    input fails, 1 when some of several fail.
    """
    batch, targets = batch_targets(inputs, output, suffix, is_target=is_target)
    failed = 0
    for path, target in zip(inputs, targets):
        try:
            note = work(path, target)
        except (McdfError, ValueError, OSError, MemoryError) as exc:
            text = str(exc) or type(exc).__name__
            message = text if str(path) in text else f"{path}: {text}"
            if not batch:
                raise UserError(message) from None
            echo(f"mcdf: error: {message}", err=True)
            failed += 1
            continue
        echo(f"{path} -> {target} {note}")
    if failed:
        echo(f"mcdf: {failed} of {len(inputs)} inputs failed", err=True)
        sys.exit(1)


def parse_effects(outline_colour: str | None, shadow: str | None, recolour) -> dict:
    """The ``render`` command's effect options as keywords of :func:`mcdf.render` (UserError when malformed)."""
    from mcdf.colours import parse_colour

    effects = {}
    try:
        if outline_colour is not None:
            effects["outline_colour"] = parse_colour(outline_colour) or (0, 0, 0, 0)
    except ValueError as exc:
        raise UserError(f"--outline-colour: {exc}") from None
    if shadow is not None:
        parts = shadow.split(",", 3)
        try:
            dx, dy, softness = (float(v) for v in parts[:3])
            if len(parts) != 4:
                raise ValueError
        except ValueError:
            raise UserError(f"--shadow: {shadow!r} is not DX,DY,SOFTNESS,COLOUR (for example 2,3,1.5,#00000080)") from None
        try:
            effects["shadow"] = (dx, dy, softness, parse_colour(parts[3]) or (0, 0, 0, 0))
        except ValueError as exc:
            raise UserError(f"--shadow: {exc}") from None
    palette = {}
    for item in recolour:
        old, sep, new = (part.strip() for part in item.partition("="))
        try:
            if not sep or not old:
                raise ValueError(f"{item!r} is not OLD=NEW (for example '#dc2828=#2850dc' or 3=white)")
            key = int(old) if old.isdigit() else "#%02x%02x%02x%02x" % (parse_colour(old) or (0, 0, 0, 0))
            palette[key] = parse_colour(new) or (0, 0, 0, 0)
        except ValueError as exc:
            raise UserError(f"--recolour: {exc}") from None
    if palette:
        effects["palette"] = palette
    return effects
