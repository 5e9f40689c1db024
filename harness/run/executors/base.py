"""The executor protocol: what the run loop hands an executor, and what an executor must do.

An executor runs the units of trials of one run session (:class:`Session`) and reports every
trial through the session: :meth:`Session.add_row` for a trial that ran, :meth:`Session.lost`
for one that could not (its worker died, it overran the hard time limit, the harness failed).
It records each worker's calibration with :meth:`Session.calibrated`. It returns when every
unit is done; KeyboardInterrupt propagates (the loop marks the run interrupted); a RunError
says in one line what went wrong and how to continue.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

from ...rundir.io import open_append
from ...reports.fmt import safe
from ...rundir.meta import RunMeta
from ...task import suites
from ..config import WARMUP_LIMIT, RunConfig
from ..journal import Journal
from ..plan import Combo, Units
from ..trials import TrialId, trial_row

SOLVER_OUTPUT = "solver-output.log"  # in the run directory: what solvers print in the workers


@dataclass
class Session:
    """One session of a run (a start or a resume), as an executor sees it."""

    cfg: RunConfig
    units: Units
    journal: Journal
    meta: RunMeta
    meta_path: Path
    modules: list[str]
    progress: object  # harness.run.progress.Progress

    def save_meta(self) -> None:
        self.meta.write(self.meta_path)

    def add_row(self, combo: Combo, row, histories=(), frames=()) -> None:
        """A trial that ran: its row, with its history and frame rows, into the journal."""
        self.journal.add_trial(combo.index, row, histories, frames)
        self.progress.advance(1, f"{combo.robot} {combo.solver} {combo.suite}")

    def lost(self, combo: Combo, index: int, text: str, status: str = "error", time_s: float | None = None) -> None:
        """A trial that could not run to its end: an error (or timeout) row saying why."""
        trial = TrialId(index, suites.trial_seed(self.cfg.seed, combo.robot, combo.suite, index))
        self.journal.add_trial(combo.index, trial_row(combo, trial, status=status, time_s=time_s, error=text))
        self.progress.advance(1)

    def note(self, key: str, text: str) -> None:
        """A worker's note for the user, printed on stderr once per ``key``."""
        seen = self.__dict__.setdefault("_notes", set())
        if key not in seen:
            seen.add(key)
            print(safe(text), file=sys.stderr)

    @property
    def output_log(self) -> Path:
        """The run directory's log of what solvers print in the workers (never ikbench's own output)."""
        return self.meta_path.parent / SOLVER_OUTPUT

    def solver_output(self, text: str) -> None:
        """Append what a worker's solvers printed to :attr:`output_log`."""
        with open_append(self.output_log) as f:
            f.write(text)

    def calibrated(self, worker: int, floor_s: float) -> None:
        """A worker's calibration, recorded in run.json (written at once)."""
        self.meta.record_calibration(worker, floor_s)
        self.save_meta()

    def floor(self, floor_s: float) -> None:
        """A call-floor sample taken after a unit."""
        self.meta.record_call_floor(floor_s)


class Executor(Protocol):
    """Runs a session's units (see the module docstring). Made by :func:`harness.run.executors.make`
    before the run writes anything, so that a bad address or a missing package fails first."""

    def run(self, session: Session) -> None: ...

    def close(self) -> None: ...


class Watch:
    """The trial in flight on a worker and when its current solve started (the hard time limit's clock)."""

    def __init__(self):
        self.current: tuple[int, float] | None = None
        self.warming = False  # the untimed warm-up solve: WARMUP_LIMIT more before it counts as hung

    def start(self, index: int, warming: bool = False) -> None:
        self.current = (index, time.monotonic())
        self.warming = warming

    def tick(self) -> None:
        if self.current is not None:
            self.current = (self.current[0], time.monotonic())
        self.warming = False

    def clear(self) -> None:
        self.current = None
        self.warming = False

    def overran(self, limit: float) -> bool:
        if self.warming:
            limit += WARMUP_LIMIT
        return self.current is not None and time.monotonic() - self.current[1] > limit

    def elapsed(self) -> float:
        return time.monotonic() - self.current[1] if self.current else 0.0
