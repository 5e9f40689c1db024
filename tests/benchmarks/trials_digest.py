"""The sha256 of a run's trials.csv without its time columns: what the same arguments reproduce exactly.

    python tests/benchmarks/trials_digest.py RUN_DIR [RUN_DIR ...]

The committed tables (results/peers.md, results/zoo.md) give this digest for each run they were made
from, so that a re-run can be checked against them without the run's files: ``ikbench run`` with the
same arguments writes the same trials.csv apart from the time columns (harness.rundir.schema.TIME_COLUMNS).
"""

from __future__ import annotations

import csv
import hashlib
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))

from harness.rundir.schema import TIME_COLUMNS  # noqa: E402


def digest(run_dir: str) -> tuple[str, int]:
    """(hex sha256, rows) of trials.csv's rows without the time columns, each row's cells joined by commas."""
    h = hashlib.sha256()
    n = 0
    with open(os.path.join(run_dir, "trials.csv"), newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        keep = [i for i, c in enumerate(header) if c not in TIME_COLUMNS]
        h.update((",".join(header[i] for i in keep) + "\n").encode())
        for row in reader:
            h.update((",".join(row[i] for i in keep) + "\n").encode())
            n += 1
    return h.hexdigest(), n


if __name__ == "__main__":
    if len(sys.argv) < 2:
        print("usage: python tests/benchmarks/trials_digest.py RUN_DIR [RUN_DIR ...]", file=sys.stderr)
        sys.exit(2)
    for d in sys.argv[1:]:
        hexd, n = digest(d)
        print(f"{hexd}  {n} rows  {d}")
