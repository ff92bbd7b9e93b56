"""Shared command-line plumbing of the motion tools (retarget, importers): one-line errors, rate
arguments, the quality-gate table.

Contract of every motion command line (issue 17/20 "bad input"): a bad argument or a bad input
file gives exactly one line on stderr naming the problem, exit code 2, and nothing written;
quality gates are printed as a table, and a failed gate means exit code 1 and no clip written
(``--keep-failed`` writes it anyway, still exit code 1).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from typing import NoReturn

from .quality import GateResult
from .resample import check_rate

EXIT_BAD_INPUT = 2
EXIT_GATES_FAILED = 1


class OneLineParser(argparse.ArgumentParser):
    """``ArgumentParser`` whose errors are one line (``prog: error: message``), exit code 2,
    instead of the usage block plus the error line."""

    def error(self, message: str) -> NoReturn:
        print(f"{self.prog}: error: {one_line(message)}", file=sys.stderr)
        raise SystemExit(EXIT_BAD_INPUT)


def one_line(message: object) -> str:
    """``str(message)`` with line breaks folded, so an error never spans several lines."""
    return " ".join(str(message).split())


def fail(prog: str, message: object) -> int:
    """Print ``prog: error: message`` (one line) on stderr and return ``EXIT_BAD_INPUT``."""
    print(f"{prog}: error: {one_line(message)}", file=sys.stderr)
    return EXIT_BAD_INPUT


def rate_type(option: str) -> Callable[[str], float]:
    """An argparse ``type=`` for a frame rate: bounded by :func:`.resample.check_rate`, so zero,
    negative, NaN and absurd values are refused while parsing, before any file is read."""

    def parse(text: str) -> float:
        try:
            return check_rate(text, option)
        except ValueError as e:
            raise argparse.ArgumentTypeError(str(e).removeprefix(f"{option} ")) from None

    parse.__name__ = "frame rate"  # argparse names the type in some messages
    return parse


def gate_table(results: Sequence[GateResult], title: str = "") -> str:
    """The gate results as an aligned text table (one gate per line)."""
    rows = [("gate", "result", "value", "limit", "detail")]
    for g in results:
        rows.append((g.name, "PASS" if g.passed else "FAIL", f"{g.value:.4g}", f"{g.limit:.4g}", g.detail))
    widths = [max(len(r[i]) for r in rows) for i in range(4)]
    lines = [title] if title else []
    for r in rows:
        lines.append("  " + "  ".join(c.ljust(w) for c, w in zip(r[:4], widths, strict=True)) + "  " + r[4])
    return "\n".join(line.rstrip() for line in lines)

