"""argparse conventions shared by the command lines: types (a value that fails one is an
argparse error: exit 2, one line naming the option, never a traceback later), the help
format (defaults shown) and the epilog (examples, exit codes)."""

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


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Keeps the description's and epilog's line breaks (the examples) and appends each
    option's default to its help, unless the default is None, False or already named."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        d = action.default
        if "%(default)" in text or d is None or d is False or d == argparse.SUPPRESS or not action.option_strings:
            return text
        if isinstance(action.default, list):
            return text + " (default: " + ",".join(f"{v:g}" if isinstance(v, float) else str(v)
                                                   for v in action.default) + ")"
        return text + " (default: %(default)s)"


def plain(doc: str) -> str:
    """A docstring paragraph for a terminal: reST ``literals`` and :role:`x` without markup."""
    import re
    text = re.sub(r":\w+:`~?([^`]+)`", r"\1", doc)
    return text.replace("``", "")


def _epilog(examples: Sequence[str], exit_codes: str) -> str | None:
    parts = []
    if examples:
        parts.append("examples:\n" + "\n".join(f"  {e}" for e in examples))
    if exit_codes:
        parts.append("exit codes: " + exit_codes)
    return "\n\n".join(parts) or None


def parser(prog: str, description: str, *, examples: Sequence[str] = (), exit_codes: str = "",
           **kw) -> argparse.ArgumentParser:
    """An ArgumentParser with the svea conventions: defaults shown, reST markup removed,
    examples and exit codes in the epilog."""
    return argparse.ArgumentParser(prog=prog, description=plain(description), epilog=_epilog(examples, exit_codes),
                                   formatter_class=HelpFormatter, **kw)


def subparser(sub: argparse._SubParsersAction, name: str, help: str, *, examples: Sequence[str] = (),
              exit_codes: str = "", **kw) -> argparse.ArgumentParser:
    """A sub-command parser with the same conventions."""
    return sub.add_parser(name, help=help, description=plain(kw.pop("description", help)),
                          epilog=_epilog(examples, exit_codes), formatter_class=HelpFormatter, **kw)


EXIT_CODES = "0 done; 2 bad input (the message names the option or file)"
EXIT_CODES_STRICT = ("0 done; 1 with --strict, when the verdict is not satisfied; 2 bad input (the message names "
                     "the option or file)")
