"""argparse types shared by the command lines: a value that fails them is an argparse
error (exit 2, one line naming the option), never a traceback later."""

from __future__ import annotations

import argparse
import math
import sys
from typing import Sequence


def finite(text: str) -> float:
    """A finite number."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return v


def positive(text: str) -> float:
    """A finite number > 0."""
    v = finite(text)
    if not v > 0.0:
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
    return v


def finite_list(text: str) -> list[float]:
    """One or more comma-separated finite numbers."""
    try:
        vals = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None
    if not vals or not all(math.isfinite(v) for v in vals):
        raise argparse.ArgumentTypeError(f"expected one or more finite numbers, got {text!r}")
    return vals


def int_in(lo: int, hi: int):
    """An integer in [lo, hi]."""
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"expected an integer in [{lo}, {hi}], got {v}")
        return v
    parse.__name__ = f"integer in [{lo}, {hi}]"
    return parse


def parse_args(parser: argparse.ArgumentParser, argv: Sequence[str] | None) -> argparse.Namespace:
    """``parser.parse_args(argv)``, refusing ``--option=--`` first: argparse takes that
    ``--`` as its end-of-options marker and hands the option an empty list, which no type
    check sees."""
    for arg in sys.argv[1:] if argv is None else argv:
        if arg.startswith("--") and arg.endswith("=--"):
            parser.error(f"argument {arg.split('=', 1)[0]}: '--' is not a value")
    return parser.parse_args(argv)
