"""Compare two pytest-benchmark JSON files on each benchmark's minimum, in units of the calibration.

Usage (from the repository root)::

    python tests/benchmarks/compare_kernels.py BASE.json NEW.json [NEW2.json ...] [--max-slowdown 1.25]

Both files come from ``pytest tests/benchmarks/test_bench_kernels.py ... --benchmark-json=FILE``
(the command is in tests/benchmarks/README.md); each benchmark carries ``extra_info.calibration_s``,
the fastest call of a fixed MuJoCo workload timed right before and after it (conftest.py). For
each benchmark in both files::

    r = (min_new / calibration_new) / (min_base / calibration_base)

The minimum over the rounds is the round no other process disturbed; the calibration next to it
divides out a machine that is slower as a whole (another CPU, or a busy host behind the virtual
CPU, which slows every round alike: measured here, every benchmark's minimum 1.50-1.57x the
baseline's in one CI run of unchanged code, and pytest-benchmark's own ``min:25%`` check failed).
A benchmark is slower when r > --max-slowdown. Given several NEW files (repeated invocations of
the same code), each benchmark is judged on its smallest r over them: a slower kernel is slower
in every invocation, a noisy moment is not (.ci/run adds an invocation while one is slower, up
to three). Benchmarks in BASE or in no NEW file are listed, not judged.

Exit status: 1 if a benchmark is slower, 0 if none is, 2 on bad input (a missing or malformed
file, a benchmark without its calibration, no benchmark in common), with one line naming it.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

DEFAULT_MAX_SLOWDOWN = 1.25


class InputError(Exception):
    """Bad input: exit 2 with the message."""


def load(path: str, label: str) -> dict[str, tuple[float, float]]:
    """{benchmark fullname: (min [s], calibration [s])} from a pytest-benchmark JSON file."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{label} {path}: no such file")
    try:
        data = json.loads(p.read_text())
        benches = data["benchmarks"]
    except (ValueError, KeyError, TypeError) as e:
        raise InputError(f"{label} {path}: not a pytest-benchmark JSON file ({e})") from None
    out = {}
    for b in benches:
        name = b.get("fullname") or b.get("name")
        try:
            low = float(b["stats"]["min"])
        except (KeyError, TypeError, ValueError):
            raise InputError(f"{label} {path}: {name} has no stats.min") from None
        cal = (b.get("extra_info") or {}).get("calibration_s")
        if not (isinstance(cal, (int, float)) and math.isfinite(cal) and cal > 0):
            raise InputError(f"{label} {path}: {name} has no extra_info.calibration_s "
                             f"(made without tests/benchmarks/conftest.py?), got {cal!r}")
        if not (math.isfinite(low) and low > 0):
            raise InputError(f"{label} {path}: {name} has stats.min {low!r}, not a positive time")
        out[name] = (low, float(cal))
    if not out:
        raise InputError(f"{label} {path}: no benchmarks")
    return out


def _us(s: float) -> str:
    return f"{s * 1e6:.3g}us"


def compare(base: dict, news: list[dict], max_slowdown: float) -> tuple[list[tuple], int]:
    """Table rows (name, base min, new min, raw ratio, calibration ratio, r, verdict) and the number slower.

    With several NEW files, a benchmark's row is that of the NEW file where its r is smallest.
    """
    rows, slower = [], 0
    names = set(base).union(*news)
    for name in sorted(names):
        present = [n[name] for n in news if name in n]
        if name not in base or not present:
            rows.append((name, "-", "-", "-", "-", "-", "only in " + ("NEW" if present else "BASE")))
            continue
        bm, bc = base[name]
        nm, nc = min(present, key=lambda mc: (mc[0] / bm) / (mc[1] / bc))
        raw, cal = nm / bm, nc / bc
        r = raw / cal
        bad = r > max_slowdown
        slower += bad
        rows.append((name, _us(bm), _us(nm), f"{raw:.2f}", f"{cal:.2f}", f"{r:.2f}",
                     f"SLOWER (> {max_slowdown:g})" if bad else "ok"))
    if not any(r[-1] in ("ok",) or r[-1].startswith("SLOWER") for r in rows):
        raise InputError("no benchmark in common between BASE and NEW")
    return rows, slower


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("base", metavar="BASE.json")
    ap.add_argument("new", metavar="NEW.json", nargs="+", help="one or more runs of the code under test")
    ap.add_argument("--max-slowdown", type=float, default=DEFAULT_MAX_SLOWDOWN, metavar="F",
                    help=f"largest tolerated normalised ratio of minima, NEW/BASE (default {DEFAULT_MAX_SLOWDOWN})")
    a = ap.parse_args(argv)
    try:
        if not (math.isfinite(a.max_slowdown) and a.max_slowdown >= 1):
            raise InputError(f"--max-slowdown must be a ratio >= 1, got {a.max_slowdown}")
        rows, slower = compare(load(a.base, "BASE"), [load(n, "NEW") for n in a.new], a.max_slowdown)
    except InputError as e:
        print(f"compare_kernels: error: {e}", file=sys.stderr)
        return 2
    head = ("benchmark", "base min", "new min", "x raw", "x calibration", "x normalised", "verdict")
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    print("  ".join(h.ljust(w) for h, w in zip(head, widths)).rstrip())
    for r in rows:
        print("  ".join(v.ljust(w) for v, w in zip(r, widths)).rstrip())
    judged = sum(1 for r in rows if r[-1] == "ok" or r[-1].startswith("SLOWER"))
    print()
    print(f"{slower} of {judged} benchmarks slower than the baseline" if slower
          else f"no benchmark slower than the baseline ({judged} compared, limit x{a.max_slowdown:g})")
    return 1 if slower else 0


if __name__ == "__main__":
    sys.exit(main())
