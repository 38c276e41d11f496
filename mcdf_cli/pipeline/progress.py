"""The progress bar of ``mcdf pipeline run``."""

from __future__ import annotations

class Progress:
    """A rich progress bar on stderr (items, items/s, ETA), or nothing."""

    def __init__(self, total: int, *, enabled: bool):
        self.total, self.enabled = total, enabled and total > 0
        self._progress = None

    def __enter__(self):
        if self.enabled:
            from rich.console import Console
            from rich.progress import (BarColumn, MofNCompleteColumn, Progress, ProgressColumn, TextColumn,
                                       TimeElapsedColumn, TimeRemainingColumn)
            from rich.text import Text

            class Rate(ProgressColumn):
                def render(self, task):
                    speed = task.finished_speed or task.speed
                    return Text("-- items/s" if speed is None else f"{speed:.1f} items/s")

            self._progress = Progress(
                TextColumn("mcdf"), BarColumn(), MofNCompleteColumn(), Rate(), TimeElapsedColumn(),
                TextColumn("ETA"), TimeRemainingColumn(), console=Console(stderr=True), transient=False)
            self._progress.start()
            self._task = self._progress.add_task("items", total=self.total)
        return self

    def __exit__(self, *exc):
        if self._progress is not None:
            self._progress.stop()
        return False

    def advance(self):
        if self._progress is not None:
            self._progress.advance(self._task)

    def wrap(self, report):
        def say(line: str) -> None:
            if self._progress is not None:
                self._progress.console.print(line, markup=False, highlight=False, soft_wrap=True)
            elif report is not None:
                report(line)
        return say
