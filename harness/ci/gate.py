"""``ikbench gate DIR --rules FILE``: check a run against explicit rules written in TOML.

A rules file (see ``results/gates.toml``)::

    baseline = "baselines/quick"      # optional: a committed run, relative to this file

    [[rule]]
    name = "dls reliable"             # optional, shown in the table
    robot = "*"                       # fnmatch pattern, or a list of them; default "*"
    solver = ["dls", "lm"]
    suite = "reachable"
    success_rate = ">= 0.95"          # metric = "OP EXPRESSION"
    iters_median = "<= 40"
    time_norm_median = "<= 1.25 * baseline"

A rule selects the run's summary rows whose robot, solver and suite match its patterns
(all three; a missing selector matches everything) and checks every metric it names on
every selected row. A metric is any numeric column of summary.csv. Its condition is an
operator (``<=``, ``<``, ``>=``, ``>``, ``==``) and an arithmetic expression of numbers,
``+ - * /``, parentheses and the name ``baseline``: the same column in the same robot x
solver x suite row of the baseline run (the rule's own ``baseline`` key, else the file's).

A check fails when the measured value is missing (an empty cell), when the expression
needs a baseline value the baseline run does not have, or when the condition is false. A
rule that selects no row at all fails too: a gate that checks nothing must not pass
silently. Exit status: 1 if any check failed, else 0. A rules file that cannot be
parsed, an unknown key (named, with the valid ones), a malformed expression, a literal
robot or solver name that does not exist, or a DIR or baseline that is not a run raise
:class:`robots.errors.InputError` or :class:`robots.errors.RunError` (exit 2).

**Re-measuring a timing failure** (``--confirm N``, default 3). Reliability, iteration and
limit figures are deterministic for a seed; times are not. A shared machine has windows of
a second or more in which a co-tenant slows a whole unit of trials, and no floor or median
taken inside that unit can see past it. So when a check on a timing metric (``time_ratio`` or a ``time_*``
column) fails with a measured value, the gate runs that robot x solver x suite again with
the run's own arguments from run.json (same seed, so the same targets; local workers, into a
temporary directory), up to N times, and judges the check again after each rerun: the
floor metrics (``time_ratio``, ``time_floor_norm``) on the run pooled with its reruns so far
(per trial the fastest measurement: noise only adds time, so a window that slowed some
blocks of trials in one attempt and others in the next leaves none slowed), the other
``time_*`` columns on the rerun alone. The check passes on the first attempt that passes; it
fails only when it still fails after all N reruns. A real slowdown is in the code, so it is
in every measurement and pooling cannot hide it; the note lists the value after every attempt. Deterministic checks are never re-measured, and
a run whose run.json lacks the arguments is judged as measured, with a note saying so.
"""

from __future__ import annotations

import ast
import fnmatch
import math
import operator
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

import robots
import solvers
from robots.errors import RunError, UnknownNameError
from robots.files import kind_problem, read_regular

from ..reports.fmt import safe, text_table
from ..task.suites import SUITES
from .remeasure import DEFAULT_CONFIRM, check_attempts, reruns
from .runs import FLOOR_METRIC, METRICS, Run, load_run, time_ratio

SELECTORS = ("robot", "solver", "suite")
TOP_KEYS = ("baseline", "rule")
MAX_RULES_BYTES = 1 << 20  # [bytes] the largest rules file read
RATIO_METRIC = "time_ratio"  # the paired floor ratio of the run against the baseline (harness.ci.runs.time_ratio)
GATE_METRICS = (*METRICS, RATIO_METRIC)
RULE_KEYS = ("name", "baseline", *SELECTORS, *GATE_METRICS)
TIMING_METRICS = frozenset({RATIO_METRIC, FLOOR_METRIC, *(m for m in METRICS if m.startswith("time_"))})
OPS = {"<=": operator.le, "<": operator.lt, ">=": operator.ge, ">": operator.gt, "==": operator.eq}
_BINOPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv}


@dataclass(frozen=True)
class Condition:
    """``OP EXPRESSION``; the expression is a parsed AST of numbers, + - * /, and ``baseline``."""

    text: str
    op: str
    expr: ast.expr
    uses_baseline: bool

    def limit(self, baseline: float | None) -> float:
        return _eval(self.expr, baseline)


@dataclass(frozen=True)
class Rule:
    index: int
    name: str
    patterns: dict[str, tuple[str, ...]]
    checks: tuple[tuple[str, Condition], ...]
    baseline: Run | None

    def selects(self, key: tuple[str, str, str]) -> bool:
        return all(any(fnmatch.fnmatchcase(v, p) for p in self.patterns[s]) for s, v in zip(SELECTORS, key))


@dataclass(frozen=True)
class CheckResult:
    rule: str
    key: tuple[str, str, str] | None
    metric: str
    measured: float | None
    condition: str
    limit: float | None
    passed: bool
    note: str = ""
    remeasured: tuple[float | None, ...] = ()  # the reruns' values, in order (--confirm)


def _eval(node: ast.expr, baseline: float | None) -> float:
    if isinstance(node, ast.Constant):
        return float(node.value)
    if isinstance(node, ast.Name):
        return float(baseline)
    if isinstance(node, ast.UnaryOp):
        v = _eval(node.operand, baseline)
        return -v if isinstance(node.op, ast.USub) else v
    return _BINOPS[type(node.op)](_eval(node.left, baseline), _eval(node.right, baseline))


def _check_expr(node: ast.expr, where: str, text: str) -> bool:
    """Validate the AST; return whether it names ``baseline``."""
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and not isinstance(node.value, bool):
        return False
    if isinstance(node, ast.Name):
        if node.id != "baseline":
            raise UnknownNameError("name", node.id, ["baseline"], f"in {where} {text!r}")
        return True
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        return _check_expr(node.operand, where, text)
    if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
        return _check_expr(node.left, where, text) | _check_expr(node.right, where, text)
    raise RunError(f"{where}: {text!r}: only numbers, + - * /, parentheses and 'baseline' are allowed")


def parse_condition(text: object, where: str) -> Condition:
    """Parse ``"OP EXPRESSION"`` (e.g. ``"<= 1.25 * baseline"``); raise RunError if malformed."""
    if not isinstance(text, str):
        raise RunError(f"{where} = {text!r} must be a string like \">= 0.95\" or \"<= 1.25 * baseline\"")
    s = text.strip()
    op = next((o for o in ("<=", ">=", "==", "<", ">") if s.startswith(o)), None)
    if op is None:
        raise RunError(f"{where} = {text!r} must start with one of {', '.join(OPS)}")
    rhs = s[len(op):].strip()
    try:
        expr = ast.parse(rhs, mode="eval").body
    except SyntaxError:
        raise RunError(f"{where} = {text!r}: {rhs!r} is not an expression") from None
    uses = _check_expr(expr, where, text)
    return Condition(text, op, expr, uses)


def _patterns(value: object, sel: str, where: str) -> tuple[str, ...]:
    pats = [value] if isinstance(value, str) else value
    if not isinstance(pats, list) or not pats or not all(isinstance(p, str) for p in pats):
        raise RunError(f"{where}: {sel} must be a pattern or a non-empty list of patterns, got {value!r}")
    known = _known(sel)
    for p in pats:
        if not any(ch in p for ch in "*?[") and known is not None and p not in known:
            raise UnknownNameError(sel, p, known, f"in {where}")
    return tuple(pats)


def _known(sel: str) -> list[str] | None:
    if sel == "robot":
        return robots.names()
    if sel == "solver":
        return solvers.names()
    return list(SUITES)


def _load_baseline(ref: object, rules_dir: Path, where: str, cache: dict) -> Run:
    if not isinstance(ref, str) or not ref:
        raise RunError(f"{where}: baseline must be a path to a run directory, got {ref!r}")
    path = (rules_dir / ref) if not Path(ref).is_absolute() else Path(ref)
    if path not in cache:
        cache[path] = load_run(path, f"baseline ({where})")
    return cache[path]


def load_rules(path: str | Path) -> list[Rule]:
    """Parse and validate a rules file; baselines are loaded here, once each.

    Raises:
        RunError, UnknownNameError: as listed in the module docstring.
    """
    p = Path(path)
    if p.is_dir():
        raise RunError(f"rules {path}: is a directory; give the TOML rules file, e.g. {p / 'gates.toml'}")
    why = kind_problem(p)
    if why == "does not exist":
        raise RunError(f"rules {path}: no such file")
    raw = read_regular(p, MAX_RULES_BYTES, RunError, f"rules {path}:")  # a FIFO or /dev/zero: refused, not read
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise RunError(f"rules {path}: not valid TOML: {e}") from None
    for k in data:
        if k not in TOP_KEYS:
            raise UnknownNameError("key", k, TOP_KEYS, f"at the top of {path}")
    raw_rules = data.get("rule")
    if not isinstance(raw_rules, list) or not raw_rules or not all(isinstance(r, dict) for r in raw_rules):
        raise RunError(f"rules {path}: no [[rule]] tables")
    cache: dict = {}
    default_baseline = data.get("baseline")
    rules = []
    for i, raw in enumerate(raw_rules, start=1):
        where = f"rule {i} of {path}"
        for k in raw:
            if k not in RULE_KEYS:
                raise UnknownNameError("key", k, RULE_KEYS, f"in {where}")
        name = raw.get("name", "")
        if not isinstance(name, str):
            raise RunError(f"{where}: name must be a string, got {name!r}")
        patterns = {s: _patterns(raw.get(s, "*"), s, where) for s in SELECTORS}
        checks = tuple((m, parse_condition(raw[m], f"{where}: {m}")) for m in GATE_METRICS if m in raw)
        if not checks:
            raise RunError(f"{where}: no metric to check; give one of {', '.join(GATE_METRICS)}")
        if any(m == RATIO_METRIC and c.uses_baseline for m, c in checks):
            raise RunError(f"{where}: {RATIO_METRIC} is already relative to the baseline; compare it with a number, "
                           f"e.g. \"<= 1.25\"")
        baseline = None
        if any(c.uses_baseline or m == RATIO_METRIC for m, c in checks):
            ref = raw.get("baseline", default_baseline)
            if ref is None:
                raise RunError(f"{where}: needs a baseline run but neither the rule nor the file names one")
            baseline = _load_baseline(ref, p.parent, where, cache)
        rules.append(Rule(i, name or f"#{i}", patterns, checks, baseline))
    return rules


def _plan(rules: list[Rule], run: Run):
    """(rule, key, metric, condition) per check, in rule order then row order; key None: the rule selects no row."""
    for rule in rules:
        keys = [k for k in sorted(run.rows) if rule.selects(k)] or [None]
        for key in keys:
            for metric, cond in rule.checks:
                yield rule, key, metric, cond


def evaluate(rules: list[Rule], run: Run) -> list[CheckResult]:
    """Every check of every rule on every row it selects, in rule order then row order."""
    out = []
    for rule, key, metric, cond in _plan(rules, run):
        if key is None:
            sel = ", ".join(f"{s}={'|'.join(rule.patterns[s])}" for s in SELECTORS)
            out.append(CheckResult(rule.name, None, metric, None, cond.text, None, False, f"no row matches {sel}"))
        else:
            out.append(check(rule, run, key, metric, cond))
    return out


def check(rule: Rule, run: Run, key: tuple[str, str, str], metric: str, cond: Condition) -> CheckResult:
    """One metric of one rule on the run's row ``key``."""
    if metric == RATIO_METRIC:
        return _ratio_check(rule, run, key, cond)
    row = run.rows.get(key)
    if row is None:
        return CheckResult(rule.name, key, metric, None, cond.text, None, False, "not in the run")
    measured = row[metric]
    base_value = None
    if cond.uses_baseline:
        brow = rule.baseline.rows.get(key)
        base_value = None if brow is None else brow[metric]
        if base_value is None:
            why = "not in the baseline" if brow is None else f"baseline has no {metric}"
            return CheckResult(rule.name, key, metric, measured, cond.text, None, False, why)
    try:
        limit = cond.limit(base_value)
    except ZeroDivisionError:
        return CheckResult(rule.name, key, metric, measured, cond.text, None, False, "limit divides by zero")
    if measured is None or not math.isfinite(measured):
        return CheckResult(rule.name, key, metric, measured, cond.text, limit, False, "no value")
    ok = OPS[cond.op](measured, limit)
    note = f"baseline {base_value:.4g}" if cond.uses_baseline else ""
    return CheckResult(rule.name, key, metric, measured, cond.text, limit, ok, note)


def _ratio_check(rule: Rule, run: Run, key, cond: Condition) -> CheckResult:
    if key not in rule.baseline.rows:
        return CheckResult(rule.name, key, RATIO_METRIC, None, cond.text, None, False, "not in the baseline")
    limit = cond.limit(None)
    r = time_ratio(rule.baseline, run, key)
    if r is None:
        return CheckResult(rule.name, key, RATIO_METRIC, None, cond.text, limit, False,
                           "no value: needs trials.csv and calibration.call_floor_s in the run and the baseline")
    return CheckResult(rule.name, key, RATIO_METRIC, r, cond.text, limit, OPS[cond.op](r, limit),
                       "paired floor vs baseline")


POOLED_METRICS = frozenset({RATIO_METRIC, FLOOR_METRIC})  # judged on the run pooled with its reruns


def confirm(rules: list[Rule], run: Run, results: list[CheckResult], attempts: int, log=None) -> list[CheckResult]:
    """Re-measure the groups whose timing checks failed, up to ``attempts`` times (module docstring).

    After each rerun of a group (:func:`harness.ci.remeasure.reruns`), ``time_ratio`` and
    ``time_floor_norm`` are judged on the run pooled with its reruns so far, the other timing
    columns on the rerun alone. Returns the results with every re-measured check replaced:
    passed when an attempt passed (that value shown), else failed with the best value;
    ``remeasured`` holds the values after each rerun. ``log`` (stderr) gets one line per rerun.
    """
    results = list(results)
    plan = list(_plan(rules, run))
    pending = [i for i, r in enumerate(results)
               if not r.passed and r.key is not None and r.metric in TIMING_METRICS
               and r.limit is not None and r.measured is not None and math.isfinite(r.measured)]
    if not pending or attempts == 0:
        return results
    values = {i: [] for i in pending}
    best = {i: results[i] for i in pending}
    for key in sorted({results[i].key for i in pending}):
        checks = [i for i in pending if results[i].key == key]
        try:
            for rerun, pooled in reruns(run, key, attempts, f"gate: timing of {'/'.join(key)} failed", log):
                for i in list(checks):
                    rule, _, metric, cond = plan[i]
                    c = check(rule, pooled if metric in POOLED_METRICS else rerun, key, metric, cond)
                    values[i].append(c.measured)
                    if c.passed or _better(c, best[i], cond.op):
                        best[i] = c
                    if c.passed:
                        checks.remove(i)
                if not checks:
                    break
        except RunError as e:
            if any(values[i] for i in checks):
                raise
            for i in checks:
                r = results[i]
                results[i] = CheckResult(r.rule, r.key, r.metric, r.measured, r.condition, r.limit, False,
                                         _join(r.note, f"not re-measured: {e}"))
                del values[i]
    for i, vals in values.items():
        first, b = results[i], best[i]
        tried = ", ".join("-" if v is None else f"{v:.4g}" for v in [first.measured, *vals])
        verdict = (f"passed on rerun {len(vals)}" if b.passed
                   else f"failed the run and {len(vals)} rerun{'s' if len(vals) != 1 else ''}")
        results[i] = CheckResult(first.rule, first.key, first.metric, b.measured, first.condition, b.limit,
                                 b.passed, _join(b.note, f"{verdict} (measured {tried})"), tuple(vals))
    return results


def _better(c: CheckResult, than: CheckResult, op: str) -> bool:
    """Is ``c`` closer to passing than ``than``: smaller for an upper bound, larger for a lower one."""
    if c.measured is None or not math.isfinite(c.measured):
        return False
    if than.measured is None or not math.isfinite(than.measured):
        return True
    return c.measured < than.measured if op in ("<", "<=") else c.measured > than.measured


def _join(*notes: str) -> str:
    return "; ".join(n for n in notes if n)


def format_table(results: list[CheckResult]) -> str:
    """A fixed-width table of every check, then a one-line tally."""
    head = ("rule", "robot", "solver", "suite", "metric", "measured", "condition", "limit", "result", "note")
    rows = []
    for r in results:
        key = r.key or ("-", "-", "-")
        rows.append((r.rule, *key, r.metric, "-" if r.measured is None else f"{r.measured:.4g}",
                     r.condition, "-" if r.limit is None else f"{r.limit:.4g}", "pass" if r.passed else "FAIL",
                     r.note))
    lines = [text_table(head, rows)]
    failed = sum(1 for r in results if not r.passed)
    recovered = sum(1 for r in results if r.passed and r.remeasured)
    extra = (f" ({recovered} timing check{'s' if recovered != 1 else ''} passed on re-measurement)"
             if recovered else "")
    lines.append("")
    lines.append(f"gate: {failed} of {len(results)} checks failed{extra}" if failed
                 else f"gate: all {len(results)} checks passed{extra}")
    return "\n".join(lines)


COMPARED_ARGS = ("n", "seed", "start", "protocol", "searches", "budget_ms", "max_iters")


def warnings(rules: list[Rule], run: Run) -> list[str]:
    """What makes the gate's comparisons with its baselines less exact than they look: a baseline
    drawn with another n, seed, start, protocol or budget, or a run under the time protocol."""
    out = []
    seen = set()
    for rule in rules:
        b = rule.baseline
        if b is None or id(b) in seen:
            continue
        seen.add(id(b))
        for k in COMPARED_ARGS:
            vb, vr = b.meta.arg(k), run.meta.arg(k)
            if k == "protocol":
                vb, vr = b.meta.protocol, run.meta.protocol
            if vb != vr and not (k in ("searches", "budget_ms") and vb is None):
                out.append(f"the run's {k} is {vr}, the baseline {b.path.parent}'s is {vb}: "
                           f"its figures are not drawn alike")
    if run.meta.protocol == "time":
        out.append("the run used --protocol time, whose success and iteration figures depend on the machine's "
                   "load: rules on them are not exact")
    return out


def run_gate(run_dir: str, rules_path: str, out=None, attempts: int = DEFAULT_CONFIRM) -> int:
    """Load the rules and the run, re-measure failed timing checks up to ``attempts`` times, print
    the table to ``out`` (stdout); return 1 if a check failed, else 0.

    Raises:
        InputError: ``attempts`` is not an integer >= 0.
        RunError, UnknownNameError: as listed in the module docstring.
    """
    check_attempts(attempts)
    rules = load_rules(rules_path)
    run = load_run(run_dir, "run")
    for line in warnings(rules, run):
        print(safe(f"gate: warning: {line}"), file=sys.stderr)
    results = confirm(rules, run, evaluate(rules, run), attempts)
    print(format_table(results), file=out or sys.stdout)
    return 0 if all(r.passed for r in results) else 1
