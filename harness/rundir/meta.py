"""run.json as one typed record: everything that reads or writes it goes through :class:`RunMeta`.

run.json holds what a run was (its arguments, plan, skipped combinations, plugins), where and
with what it ran (machine, git commit, package versions, one entry per session), its state
(``status``: running, interrupted, failed with a ``reason``, complete) and the calibration its times are normalised by.
The JSON object is the stored form; the accessors below are the only way in.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

from robots.errors import RunError

from .io import check_target, write_json
from .schema import TIME_COLUMNS

STATUSES = ("running", "interrupted", "failed", "complete")


def now() -> str:
    """The current UTC time as run.json writes it."""
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def _number(v) -> float | None:
    if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
        return float(v)
    return None


@dataclass
class RunMeta:
    """The record of one run (run.json).

    Attributes:
        data: the JSON object as stored.
    """

    data: dict = field(default_factory=dict)

    # --- reading and writing -----------------------------------------------------------------

    @classmethod
    def read(cls, path: str | Path) -> "RunMeta":
        """run.json at ``path``.

        Raises:
            RunError: it cannot be read, is not JSON, or is not a JSON object.
        """
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, ValueError) as e:
            raise RunError(f"{path}: not a valid run.json ({type(e).__name__}: {e})") from None
        if not isinstance(data, dict):
            raise RunError(f"{path}: not a valid run.json (not a JSON object)")
        return cls(data)

    def write(self, path: str | Path) -> None:
        """Write the record to ``path``, atomically."""
        write_json(path, self.data)

    def write_in_place(self, path: str | Path) -> None:
        """Overwrite ``path`` in place: when the disk is full, the blocks of the old file are the only room."""
        data = (json.dumps(self.data, indent=2, default=str) + "\n").encode()
        check_target(path)
        with open(path, "r+b") as f:
            f.write(data)
            f.truncate()

    @classmethod
    def new(cls, *, args: dict, plan: list, skipped: list, plugins: list, machine: dict, git: dict,
            versions: dict, calibration: str, workers: int, protocol: dict, solvers: dict,
            robots: dict | None = None) -> "RunMeta":
        """The record of a run that starts now (``solvers``: every solver's full parameters, by label;
        ``robots``: where each robot came from and what loading it changed, by label)."""
        t = now()
        return cls({
            "ikbench": "run", "status": "running", "args": args, "seed": args.get("seed"),
            "start_time": t, "end_time": None,
            "sessions": [{"start": t, "workers": workers}],
            "machine": machine, "git": git, "versions": versions, "plugins": list(plugins),
            "plan": [list(c) for c in plan], "skipped": skipped, "protocol": protocol, "solvers": solvers,
            "robots": robots or {},
            "calibration": {"workload": calibration, "workers": [], "call_floor_s": None},
            "columns": {"time": list(TIME_COLUMNS)},
        })

    # --- what the run was ------------------------------------------------------------------

    @property
    def status(self) -> str | None:
        return self.data.get("status")

    @property
    def reason(self) -> str | None:
        """Why the run failed (status "failed"), or None."""
        r = self.data.get("reason")
        return r if isinstance(r, str) else None

    @property
    def args(self) -> dict:
        """The run's arguments (RunConfig.to_dict()); {} when missing."""
        a = self.data.get("args")
        return a if isinstance(a, dict) else {}

    def arg(self, key: str, default=None):
        """One argument of the run, or ``default`` when it is missing or null."""
        v = self.args.get(key)
        return default if v is None else v

    @property
    def plan(self) -> list[tuple[str, str, str]]:
        return [tuple(c) for c in self.data.get("plan", [])]

    @property
    def skipped(self) -> list[dict]:
        s = self.data.get("skipped", [])
        return [x for x in s if isinstance(x, dict)] if isinstance(s, list) else []

    @property
    def robots(self) -> dict[str, dict]:
        """Label -> the record of each robot (source file and sha256, ee, home, notes); {} when missing."""
        r = self.data.get("robots")
        return {k: v for k, v in r.items() if isinstance(v, dict)} if isinstance(r, dict) else {}

    @property
    def protocol(self) -> str:
        """The protocol of the run ("single" for runs recorded before protocols were named)."""
        return self.arg("protocol", "single")

    @property
    def plugins(self) -> list[str]:
        return list(self.data.get("plugins", []))

    @property
    def git_commit(self) -> str | None:
        g = self.data.get("git")
        return g.get("commit") if isinstance(g, dict) else None

    @property
    def git_dirty(self) -> bool:
        g = self.data.get("git")
        return bool(g.get("dirty")) if isinstance(g, dict) else False

    @property
    def sessions(self) -> list[dict]:
        return self.data.setdefault("sessions", [])

    @property
    def session(self) -> int:
        """The index of the current (last) session."""
        return len(self.sessions) - 1

    # --- the calibration -------------------------------------------------------------------

    @property
    def call_floor_s(self) -> float | None:
        """One calibration call at the run's fastest [s], or None when the run has none."""
        cal = self.data.get("calibration")
        low = _number(cal.get("call_floor_s")) if isinstance(cal, dict) else None
        return low if low is not None and low > 0 else None

    def with_call_floor(self, floor_s: float) -> "RunMeta":
        """A copy whose calibration call floor is ``floor_s``."""
        cal = dict(self.data.get("calibration") or {}, call_floor_s=floor_s)
        return RunMeta(dict(self.data, calibration=cal))

    def record_calibration(self, worker: int, floor_s: float) -> None:
        """Add a worker's calibration (one call of the workload at its fastest [s]) to the record."""
        cal = self.data["calibration"]
        session = self.session
        entry = next((e for e in cal["workers"] if e["session"] == session and e["worker"] == worker), None)
        if entry is None:
            entry = {"session": session, "worker": worker, "first_s": floor_s, "floors_s": []}
            cal["workers"].append(entry)
        entry["floors_s"].append(floor_s)
        entry["count"] = len(entry["floors_s"])
        self.record_call_floor(floor_s)

    def record_call_floor(self, floor_s: float) -> None:
        """Keep the smallest call floor of the run (a calibration's, or a sample after a unit)."""
        cal = self.data["calibration"]
        old = _number(cal.get("call_floor_s"))
        cal["call_floor_s"] = floor_s if old is None else min(old, floor_s)
        cal["call_floor_samples"] = cal.get("call_floor_samples", 0) + 1

    # --- sessions and state ----------------------------------------------------------------

    def begin_session(self, workers: int, git: dict) -> None:
        self.sessions.append({"start": now(), "workers": workers, "git": git})

    def end_session(self, status: str, reason: str | None = None) -> None:
        """Mark the run ``status`` (interrupted, failed or complete) and end the current session;
        ``reason``: why it failed (kept in run.json's ``reason`` and the session's, until a later session)."""
        if status not in STATUSES:
            raise ValueError(f"status {status!r} not one of {STATUSES}")
        t = now()
        self.data["status"] = status
        if reason:
            self.data["reason"] = reason
            self.sessions[-1]["reason"] = reason
        else:
            self.data.pop("reason", None)
        if status == "complete":
            self.data["end_time"] = t
        self.sessions[-1]["end"] = t

    def dask_session(self, entry: dict) -> dict:
        """Add the Dask record of this session (scheduler, threads, workers) and return it."""
        d = self.data.setdefault("dask", {"sessions": []})
        d["sessions"].append(entry)
        return entry
