"""``ikbench run --batch``: a unit's point-suite trials go to ``solve_batch`` in one call."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from harness.run import config, loop
from harness import rundir

# max_dq_norm comes from per-iteration histories, which a batch does not keep.
DROP = set(rundir.TIME_COLUMNS) | {"max_dq_norm"}


def _rows(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    keep = [i for i, c in enumerate(rows[0]) if c not in DROP]
    return [[r[i] for i in keep] for r in rows]


def _cfg(**kw):
    base = dict(robots=("planar2", "panda"), solvers=("lm-fast", "dls"), suites=("reachable", "unreachable", "trajectory"),
                n=12, seed=3, workers=1, max_iters=100)
    base.update(kw)
    return config.RunConfig(**base)


@pytest.fixture(scope="module")
def single(tmp_path_factory):
    out = tmp_path_factory.mktemp("single") / "run"
    loop.run(_cfg(), out, progress=False)
    return out


@pytest.mark.parametrize("workers", [1, 2])
@pytest.mark.slow
def test_batch_run_gives_the_single_solve_results(single, tmp_path, workers):
    """--batch gives the same trials.csv as single solves (apart from times and max_dq_norm), any worker count."""
    out = tmp_path / "batch"
    loop.run(_cfg(batch=True, workers=workers), out, progress=False)
    assert _rows(out / "trials.csv") == _rows(single / "trials.csv")


def test_batch_rows_carry_per_solve_times_and_no_histories(tmp_path):
    """Each batched trial's time is the batch's share (positive, finite); batched point trials keep no
    history (dls has no restart mechanism of its own, so its searches run one by one, with histories)."""
    out = tmp_path / "batch"
    loop.run(_cfg(batch=True, suites=("reachable",)), out, progress=False)
    with open(out / "trials.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    times = np.array([float(r["time_s"]) for r in rows])
    assert len(rows) == 2 * 2 * 12 and np.all(np.isfinite(times)) and np.all(times > 0)
    assert all(r["max_dq_norm"] == "" for r in rows if r["solver"] == "lm-fast")
    with open(out / "histories.csv", newline="") as f:
        assert not [r for r in csv.DictReader(f) if r["solver"] == "lm-fast"]
