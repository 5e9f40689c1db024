"""What a peer adapter adds to its library's own call, measured side by side.

Usage (from the repository root)::

    python tests/benchmarks/adapter_overhead.py --robots panda,ur5e,iiwa7 --n 300

For every robot, the first ``n`` trials of the ``reachable`` suite (seed ``--seed``) give the
targets, starts and seeds. Per peer, on each trial:

- A: the adapter's ``call`` from :meth:`solvers.base.Solver.prepare`, timed as the harness times a
  solve (:func:`harness.run.timing.timed`: gc off, a deadline handed to the call);
- B: the library called directly as its user writes it (:mod:`harness.run.direct`, which
  ``ikbench bench`` times too), on the same target and start, built from the same library objects,
  timed by the same function.

A and B alternate (A B in one round, B A in the next, over ``--rounds`` rounds), so that both see
the same machine state: on a shared machine only such side-by-side ratios mean anything, never a
time alone. Per trial, the median over the rounds; then the median over trials of A and of B,
their ratio and the median per-trial difference, each with a 95% bootstrap interval over trials.
An adapter passes when its ratio is at most 1.10 or its median difference at most 5 us.
Before timing, each trial's A and B answers are compared (q to the bit): "same" counts the trials
where they agree, so that both sides are known to do the same work.

``lm-fast`` is measured the same way: A is ``FastLM``'s ``call`` (its ``solve``, the base class's
default), B the compiled kernel ``solve_single`` on preallocated arrays. For a peer that returns every
solution (eaik, ik-geo, frankik) "same" compares the adapter's solution set with the direct call's,
mapped into the limits and ordered as the adapter does.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))

import robots  # noqa: E402
import solvers  # noqa: E402
from harness.run.direct import DIRECT  # noqa: E402
from harness.run.timing import timed  # noqa: E402
from harness.task import suites  # noqa: E402

TOL_POS, TOL_ROT = 1e-4, 1e-3
BUDGET_NS = 10**10  # the deadline handed to each timed call: far enough never to stop a solve
MAX_RATIO, MAX_DIFF_US = 1.10, 5.0


# --- measurement ----------------------------------------------------------------------------------


def bootstrap(a: np.ndarray, b: np.ndarray, reps: int, rng) -> tuple[tuple[float, float], tuple[float, float]]:
    """95% intervals over trials of median(a) / median(b) and of median(a - b)."""
    n = len(a)
    idx = rng.integers(0, n, size=(reps, n))
    ratios = np.median(a[idx], axis=1) / np.median(b[idx], axis=1)
    diffs = np.median(a[idx] - b[idx], axis=1)
    return tuple(np.percentile(ratios, [2.5, 97.5])), tuple(np.percentile(diffs, [2.5, 97.5]))


def measure(peer: str, robot, trials, rounds: int, max_iters: int, boot: int, rng) -> dict | None:
    adapter = solvers.make(peer)
    kin = robot.kinematics()
    if not adapter.supports(kin)[0]:
        return None
    pairs, same = [], 0
    for t in trials:
        call, finish = adapter.prepare(kin, t.target, t.q0, TOL_POS, TOL_ROT, max_iters, seed=t.seed,
                                       record=False)
        direct, answer = DIRECT[peer](adapter, kin, t.target, t.q0, t.seed, max_iters, TOL_POS, TOL_ROT)
        res = finish(call(None))  # both once untimed: first-call costs, and the check that they agree
        got = answer(direct(None))
        if res.solutions is not None and getattr(got, "ndim", 1) == 2:  # every solution: the same set
            from solvers.peers._solutions import admit

            lim = kin.joint_limits
            got, mine = admit(got, np.asarray(t.q0, dtype=float), lim[:, 0], lim[:, 1]), res.solutions
            same += bool(got.shape == mine.shape and np.array_equal(got, mine))
        else:
            same += bool(np.array_equal(res.q, got))
        pairs.append((call, direct))
    A = np.empty((rounds, len(trials)))
    B = np.empty((rounds, len(trials)))
    for r in range(rounds):
        for i, (call, direct) in enumerate(pairs):
            if (r + i) % 2 == 0:
                A[r, i] = timed(call, BUDGET_NS)[2]
                B[r, i] = timed(direct, BUDGET_NS)[2]
            else:
                B[r, i] = timed(direct, BUDGET_NS)[2]
                A[r, i] = timed(call, BUDGET_NS)[2]
    a, b = np.median(A, axis=0) * 1e6, np.median(B, axis=0) * 1e6  # [us] per trial
    (r_lo, r_hi), (d_lo, d_hi) = bootstrap(a, b, boot, rng)
    ratio, diff = float(np.median(a) / np.median(b)), float(np.median(a - b))
    return dict(robot=robot.name, peer=peer, n=len(trials), direct=float(np.median(b)), adapter=float(np.median(a)),
                ratio=ratio, r_lo=r_lo, r_hi=r_hi, diff=diff, d_lo=d_lo, d_hi=d_hi, same=same,
                ok=ratio <= MAX_RATIO or diff <= MAX_DIFF_US)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robots", default="panda,ur5e,iiwa7")
    ap.add_argument("--peers", default="pybullet,rtb-lm,ikpy,mink,pink,trac-ik,eaik,ik-geo,frankik,pyroki,lm-fast")
    ap.add_argument("--n", type=int, default=300, help="trials per robot (reachable suite)")
    ap.add_argument("--rounds", type=int, default=3, help="timed A/B pairs per trial")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-iters", type=int, default=200)
    ap.add_argument("--boot", type=int, default=2000, help="bootstrap resamples")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    warnings.simplefilter("ignore", DeprecationWarning)
    print(f"# {' '.join(sys.argv)}")
    print(f"# {time.strftime('%Y-%m-%d %H:%M:%S %Z')}, load average {os.getloadavg()[0]:.2f} "
          f"on {os.cpu_count()} cores; times are medians of alternating A/B measurements, compare only "
          f"the two columns of a row")
    print("| robot | peer | n | direct median [us] | adapter median [us] | ratio [95% CI] "
          "| difference [us] [95% CI] | same q | within 10% or 5 us |")
    print("|---|---|---:|---:|---:|---|---|---:|---|")
    failed = []
    for name in args.robots.split(","):
        robot = robots.load(name)
        trials = suites.make("reachable", robot, args.n, seed=args.seed)
        for peer in args.peers.split(","):
            if not solvers.available(peer)[0]:
                print(f"| {name} | {peer} | - | not installed | | | | | |")
                continue
            row = measure(peer, robot, trials, args.rounds, args.max_iters, args.boot, rng)
            if row is None:
                print(f"| {name} | {peer} | - | not supported | | | | | |")
                continue
            print(f"| {name} | {peer} | {row['n']} | {row['direct']:.1f} | {row['adapter']:.1f} "
                  f"| {row['ratio']:.3f} [{row['r_lo']:.3f}, {row['r_hi']:.3f}] "
                  f"| {row['diff']:+.1f} [{row['d_lo']:+.1f}, {row['d_hi']:+.1f}] "
                  f"| {row['same']}/{row['n']} | {'yes' if row['ok'] else 'NO'} |", flush=True)
            if not row["ok"]:
                failed.append(f"{name}/{peer}")
    if failed:
        print(f"# over 10% and 5 us: {', '.join(failed)}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
