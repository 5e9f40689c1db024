"""How numbers and tables look in every report: one time formatter, one text-table renderer, one escaper.

Text that comes from a benchmark file, a label, a model file or a path reaches the terminal through
:func:`safe`: its control characters escaped, so that it can neither clear the screen, set the window
title, move the cursor nor start a line of its own.
"""

from __future__ import annotations

import math
import re

# C0 controls (newlines and escape sequences included), DEL, C1 controls, the line and paragraph separators
# and the bidirectional embeddings, overrides and isolates (which reorder what follows them on the line).
_UNSAFE = re.compile("[\x00-\x1f\x7f-\x9f\u061c\u200e\u200f\u2028\u2029\u202a-\u202e\u2066-\u2069]")
_NAMED = {"\n": "\\n", "\r": "\\r", "\t": "\\t"}


def _escape(m) -> str:
    c = m.group(0)
    o = ord(c)
    return _NAMED.get(c) or (f"\\x{o:02x}" if o < 0x100 else f"\\u{o:04x}")


def safe(text) -> str:
    """``text`` fit for one line of a terminal: every control character escaped (``\\x1b``, ``\\n``, ``\\u202e``)."""
    s = str(text)
    return _UNSAFE.sub(_escape, s) if _UNSAFE.search(s) else s


def safe_lines(text) -> str:
    """Lines of text, each made :func:`safe` (the newlines between them kept)."""
    return "\n".join(safe(line) for line in str(text).split("\n"))


def to_float(x) -> float:
    """``x`` as a float, NaN when it is missing or not a number."""
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


def num(x, fmt: str) -> str:
    """``x`` formatted with ``fmt``, or "-" when missing."""
    return "-" if x is None else format(x, fmt)


def time_text(seconds, sep: str = "", micro: str = "us", missing: str = "-") -> str:
    """A time [s] with 3 significant digits in ns, us, ms or s, whichever keeps the number under 1000
    ("850ns", "12.3us", "4.56ms", "1.23s"); ``sep`` goes between number and unit."""
    v = to_float(seconds)
    if not math.isfinite(v):
        return missing
    for unit, scale in (("ns", 1e-9), (micro, 1e-6), ("ms", 1e-3)):
        if abs(v) / scale < 999.5:
            return f"{v / scale:.3g}{sep}{unit}"
    return f"{v:.3g}{sep}s"


def text_table(head, rows, right=(), rule: bool = False) -> str:
    """A fixed-width text table: columns padded to their widest cell, left-aligned except the
    column indices in ``right``; ``rule`` draws a line of dashes under the header."""
    rows = [tuple(safe(c) for c in r) for r in rows]
    head = [safe(h) for h in head]
    widths = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(head)]

    def line(cells):
        return "  ".join(c.rjust(w) if i in right else c.ljust(w) for i, (c, w) in enumerate(zip(cells, widths))).rstrip()

    out = [line(head)]
    if rule:
        out.append("  ".join("-" * w for w in widths))
    out += [line(r) for r in rows]
    return "\n".join(out)
