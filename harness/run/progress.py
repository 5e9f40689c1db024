"""Progress of a run on stderr: a rich bar with an ETA on a terminal, else a plain line now and then."""

from __future__ import annotations

import math
import sys
import time

from ..reports.fmt import safe

LOG_EVERY = 30.0  # [s] between progress lines when stderr is not a terminal


def hms(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    m, s = divmod(int(seconds), 60)
    h, m = divmod(m, 60)
    return f"{h}:{m:02d}:{s:02d}"


class Progress:
    """Progress with an ETA on stderr: a rich bar on a terminal, else a plain line every LOG_EVERY seconds
    (CI logs), or nothing."""

    def __init__(self, total: int, enabled: bool = True):
        self.p = None
        self.plain = False
        self.total, self.done = total, 0
        self.t0 = self.last = time.monotonic()
        if not enabled or total == 0:
            return
        if not sys.stderr.isatty():
            self.plain = True
            return
        from rich.console import Console
        from rich.progress import (BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn, TimeRemainingColumn)
        from rich.progress import Progress as RichProgress

        self.p = RichProgress(TextColumn("[bold]ikbench run"), BarColumn(), MofNCompleteColumn(),
                              TextColumn("trials"), TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
                              TextColumn("{task.description}"),
                              console=Console(stderr=True), transient=False, refresh_per_second=4)
        self.p.start()
        self.task = self.p.add_task("", total=total)

    def advance(self, n: int = 1, text: str | None = None):
        self.done += n
        if self.p is not None:
            from rich.markup import escape  # a label's [brackets] are text, not rich markup

            self.p.update(self.task, advance=n, **({"description": escape(safe(text))} if text is not None else {}))
        elif self.plain and time.monotonic() - self.last >= LOG_EVERY:
            self.last = now = time.monotonic()
            rate = self.done / max(now - self.t0, 1e-9)
            eta = (self.total - self.done) / rate if rate > 0 else math.inf
            print(f"ikbench run: {self.done}/{self.total} trials, {rate:.1f}/s, ETA {hms(eta)}"
                  + (f" ({safe(text)})" if text else ""), file=sys.stderr, flush=True)

    def close(self):
        if self.p is not None:
            self.p.stop()
            self.p = None
