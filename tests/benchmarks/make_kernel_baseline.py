"""Make results/baselines/benchmarks/kernels.json from several invocations of the micro-benchmarks.

Usage (from the repository root; each FILE from the pytest command in tests/benchmarks/README.md
with ``--benchmark-json=FILE``)::

    python tests/benchmarks/make_kernel_baseline.py 1.json 2.json 3.json [...] --out results/baselines/benchmarks/kernels.json

Per benchmark, the entry kept is the one from the invocation whose minimum in units of its
calibration (tests/benchmarks/conftest.py) is the median over the invocations. One invocation's
benchmark may have run in the host's slow state while a calibration side caught the fast one,
or the other way round (see conftest.py); a baseline made of such a pair would make every later
comparison of that benchmark look slower or faster. The median of three or more is neither.
The file keeps pytest-benchmark's JSON layout (machine and commit of the first invocation);
each benchmark's ``extra_info.baseline_of`` says which invocation it came from and the
normalised values of all.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("files", nargs="+", metavar="FILE")
    ap.add_argument("--out", required=True)
    a = ap.parse_args(argv)
    if len(a.files) < 3:
        print("make_kernel_baseline: error: give at least 3 invocations (the median needs them)", file=sys.stderr)
        return 2
    runs = [json.loads(Path(f).read_text()) for f in a.files]
    by_name = [{b["fullname"]: b for b in r["benchmarks"]} for r in runs]
    names = set(by_name[0]).intersection(*by_name[1:])
    out = dict(runs[0])
    chosen = []
    for b0 in runs[0]["benchmarks"]:
        name = b0["fullname"]
        if name not in names:
            continue
        entries = [(m[name]["stats"]["min"] / m[name]["extra_info"]["calibration_s"], i, m[name])
                   for i, m in enumerate(by_name)]
        med = statistics.median_low([e[0] for e in entries])
        norm, i, entry = next(e for e in entries if e[0] == med)
        entry = json.loads(json.dumps(entry))
        entry["extra_info"]["baseline_of"] = {"invocation": a.files[i], "normalised": [e[0] for e in entries],
                                              "files": a.files}
        chosen.append(entry)
    out["benchmarks"] = chosen
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(out, indent=1))
    print(f"wrote {a.out}: {len(chosen)} benchmarks, each the median of {len(runs)} invocations")
    return 0


if __name__ == "__main__":
    sys.exit(main())
