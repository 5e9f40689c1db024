"""The plan of a run: its combinations (robot x solver x suite) and the units of trials handed to workers."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from .config import RunConfig

UNIT_MAX = 25  # trials per unit handed to a worker


@dataclass(frozen=True)
class Combo:
    """One robot x solver x suite of a run (by their labels), with its index in the plan (and its journal files)."""

    index: int
    robot: str
    solver: str
    suite: str

    @property
    def key(self) -> tuple[str, str, str]:
        return (self.robot, self.solver, self.suite)


def plan(cfg: RunConfig) -> tuple[list[Combo], list[dict]]:
    """The combinations to run, sorted (robot, solver, suite), and the skipped ones with reasons."""
    skipped: list[dict] = []
    pairs = []
    for rname in sorted(cfg.robot_labels):
        robot = cfg.robot(rname).load()
        kin = robot.kinematics()
        for sname in sorted(cfg.solver_labels):
            spec = cfg.solver(sname)
            cls = spec.cls()
            ok, how = cls.available()
            if not ok:
                skipped.append({"robot": rname, "solver": sname, "reason": f"unavailable: {how}"})
                continue
            try:
                solver = cls(**spec.params)
                ok, why = solver.supports(kin)
            except Exception as e:  # a broken solver is skipped, never a crash of the run
                ok, why = False, f"cannot be constructed: {type(e).__name__}: {e}"
            if not ok:
                skipped.append({"robot": rname, "solver": sname, "reason": why or "not supported"})
                continue
            pairs.append((rname, sname))
    combos = [Combo(i, r, s, x) for i, (r, s, x) in
              enumerate((r, s, x) for r, s in pairs for x in sorted(cfg.suites))]
    return combos, skipped


class Units:
    """The work units (combo, [indices]) of the trials not done yet, made lazily.

    Only the current combination's indices are held, so memory stays bounded whatever n;
    units given back (a worker was lost) are handed out first.

    Args:
        combos: the plan.
        cfg: the run's configuration (n).
        done: combo index -> its trial indices already done (the journal's; anything with ``in`` and ``len``).
        workers: worker threads the units are cut for (about two units per worker per combination).
    """

    def __init__(self, combos, cfg: RunConfig, done, workers: int):
        self.size = max(1, min(UNIT_MAX, math.ceil(max(cfg.n_for(c.suite) for c in combos or [Combo(0, "", "", "")])
                                                  / max(1, 2 * workers))))
        self.cfg = cfg
        self.done = done
        self.combos = combos
        self.back: deque = deque()
        self.remaining = sum(cfg.n_for(c.suite) - len(done(c.index)) for c in combos)
        self._gen = self._make()
        self._next = next(self._gen, None)

    def recut(self, workers: int) -> "Units":
        """The same remaining work cut for another number of worker threads."""
        return Units(self.combos, self.cfg, self.done, workers)

    def _make(self):
        for c in self.combos:
            done = self.done(c.index)
            chunk: list[int] = []
            for i in range(self.cfg.n_for(c.suite)):  # never a list of all n indices: memory stays bounded for any n
                if i not in done:
                    chunk.append(i)
                    if len(chunk) == self.size:
                        yield c, chunk
                        chunk = []
            if chunk:
                yield c, chunk

    def __bool__(self) -> bool:
        return bool(self.back) or self._next is not None

    def popleft(self):
        if self.back:
            return self.back.popleft()
        item, self._next = self._next, next(self._gen, None)
        return item

    def appendleft(self, item) -> None:
        self.back.appendleft(item)
