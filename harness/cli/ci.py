"""``ikbench verify``, ``ikbench compare`` and ``ikbench gate``: the command lines of :mod:`harness.ci`."""

from __future__ import annotations

from ..ci import compare, gate, verify
from ..ci.remeasure import DEFAULT_CONFIRM
from .args import confirm_count, number


def add_subcommands(sub) -> None:
    """Register ``ikbench verify``, ``ikbench compare`` and ``ikbench gate``."""
    p = sub.add_parser("verify", help="re-check every verdict of a run from its stored answers; exit 1 on a "
                                      "mismatch",
                       description="Re-check every trial of run DIR from the target, start and answer kept in its "
                                   "trials.csv: MuJoCo FK (and pinocchio's, where installed) and the joint limits "
                                   "against the run's tolerances; exit 1 naming the rows whose verdict or errors "
                                   "disagree with their answer.")
    p.add_argument("dir", metavar="DIR", help="a run directory written by ikbench run")
    p.set_defaults(func=lambda a: verify.run_verify(a.dir))

    p = sub.add_parser("compare", help="compare two runs; exit 1 on a regression beyond the thresholds",
                       description="Compare NEW against BASE per robot x solver x suite; exit 1 if NEW is slower "
                                   "or less reliable beyond the thresholds (rules: docs/ci.md).")
    p.add_argument("base", metavar="BASE", help="run directory or summary.csv of the reference run")
    p.add_argument("new", metavar="NEW", help="run directory or summary.csv of the run under test")
    p.add_argument("--max-slowdown", type=number, default=compare.DEFAULT_MAX_SLOWDOWN, metavar="F",
                   help="largest tolerated time ratio NEW/BASE: of paired per-iteration time floors when both "
                        "runs have trials.csv, else of time_norm_median or time_median_s "
                        f"(default {compare.DEFAULT_MAX_SLOWDOWN})")
    p.add_argument("--max-success-drop", type=number, default=compare.DEFAULT_MAX_SUCCESS_DROP, metavar="P",
                   help="largest tolerated success-rate drop in percentage points, beyond the 95%% interval "
                        f"(default {compare.DEFAULT_MAX_SUCCESS_DROP})")
    p.add_argument("--confirm", type=confirm_count, default=DEFAULT_CONFIRM, metavar="N",
                   help="re-measure a group of NEW that is slower up to N times, with NEW's run.json arguments "
                        "and the code here, before calling it slower (a noisy moment is not a regression; "
                        f"default {DEFAULT_CONFIRM}; 0: judge as measured)")
    p.set_defaults(func=lambda a: compare.run_compare(a.base, a.new, a.max_slowdown, a.max_success_drop,
                                                      attempts=a.confirm))

    p = sub.add_parser("gate", help="check a run against TOML rules; exit 1 with a table of what fell short",
                       description="Check the run in DIR against the rules in FILE (see results/gates.toml).")
    p.add_argument("dir", metavar="DIR", help="run directory (with summary.csv)")
    p.add_argument("--rules", required=True, metavar="FILE", help="TOML rules file, e.g. results/gates.toml")
    p.add_argument("--confirm", type=confirm_count, default=DEFAULT_CONFIRM, metavar="N",
                   help=f"re-measure a group whose timing check failed up to N times before failing it, so "
                        f"that a noisy moment is not a regression (default {DEFAULT_CONFIRM}; 0: judge as measured)")
    p.set_defaults(func=lambda a: gate.run_gate(a.dir, a.rules, attempts=a.confirm))
