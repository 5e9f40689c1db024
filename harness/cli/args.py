"""The argument types of every ``ikbench`` command: one definition each, one message each."""

from __future__ import annotations

import argparse
import math


def pos_int(text):
    """A positive integer."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return v


def bounded_int(top: int, low: int = 1):
    """An integer from ``low`` (1 or 0) to ``top``."""
    def parse(text):
        v = pos_int(text) if low == 1 else nonneg_int(text)
        if v > top:
            what = "a positive" if low == 1 else "a non-negative"
            raise argparse.ArgumentTypeError(f"must be {what} integer at most {top}, got {text!r}")
        return v
    return parse


def bounded_float(top: float, unit: str = ""):
    """A positive finite number at most ``top``."""
    def parse(text):
        v = pos_float(text)
        if v > top:
            raise argparse.ArgumentTypeError(f"must be a positive number at most {top:g}{unit}, got {text!r}")
        return v
    return parse


def nonneg_int(text):
    """An integer >= 0."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {text!r}")
    return v


def pos_float(text):
    """A positive finite number."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive finite number, got {text!r}")
    return v


def number(text):
    """Any number (compare's thresholds are checked for range by compare itself)."""
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None


MAX_CONFIRM = 100  # --confirm: reruns of a slower group


def confirm_count(text):
    """``--confirm`` of compare and gate: reruns of a slower group, an integer from 0 to MAX_CONFIRM."""
    try:
        v = int(text)
    except ValueError:
        v = -1
    if v < 0 or v > MAX_CONFIRM:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer at most {MAX_CONFIRM} (reruns of a slower "
                                         f"group), got {text!r}")
    return v


def names(text):
    """A comma-separated list of names."""
    return [t.strip() for t in text.split(",") if t.strip()]


def solver_tokens(text):
    """A comma-separated list of solvers, where ``name(key=value, ...)`` keeps its commas."""
    from ..run.specs import split_top

    return split_top(text)
