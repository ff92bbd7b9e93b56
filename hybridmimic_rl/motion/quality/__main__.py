"""Gate report of a folder of clips (the command line of :mod:`.report`).

    python -m hybridmimic_rl.motion.quality data/motions [--out FILE.md]

Prints a markdown table, one row per ``*.npz`` below the folder: duration, foot skate and hover
on the stance frames, the CoM's vertical acceleration in the flights (frame by frame), the
joint-limit margin and the gates (all pass, or which fail by how much). Exit code 1 if any clip
fails a gate, 2 for a missing or empty folder or an unreadable clip (one line on stderr).
"""

from __future__ import annotations

import sys
from pathlib import Path

from hybridmimic_rl.motion.cli import EXIT_GATES_FAILED, OneLineParser, fail
from hybridmimic_rl.motion.clip import MotionFormatError
from hybridmimic_rl.motion.quality.report import markdown, report_rows

PROG = "python -m hybridmimic_rl.motion.quality"


def main(argv: list[str] | None = None) -> int:
    """Parse, measure every clip, print (and optionally write) the table."""
    p = OneLineParser(prog=PROG, description="Gate report of a folder of motion clips.")
    p.add_argument("folder", type=Path, help="folder of .npz clips (searched recursively), e.g. data/motions")
    p.add_argument("--out", type=Path, default=None, help="also write the table to this markdown file")
    a = p.parse_args(argv)
    try:
        rows = report_rows(a.folder)
    except (FileNotFoundError, MotionFormatError, ValueError, OSError) as e:
        return fail(PROG, e)
    table = markdown(rows)
    print(table)
    if a.out is not None:
        a.out.write_text(table + "\n")
    bad = [r.name for r in rows if r.failed]
    tail = f"; failing: {', '.join(bad)}" if bad else ""
    print(f"{len(rows) - len(bad)} of {len(rows)} clips pass every gate{tail}")
    return EXIT_GATES_FAILED if bad else 0


if __name__ == "__main__":
    sys.exit(main())
