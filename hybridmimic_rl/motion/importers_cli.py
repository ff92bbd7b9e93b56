"""Command line of the motion importers (:mod:`.importers`).

    python -m hybridmimic_rl.motion.importers_cli in.csv out.npz [--fps 30] [--fps-out 50]
        [--format csv|gmr|mjlab|npz] [--joint-names FILE] [--keep-failed]

Bad input (an unreadable or malformed file, a frame rate outside 1-1000 Hz, a resample longer
than ``MAX_FRAMES``): one line on stderr, exit code 2, nothing written. Rates are checked while
the arguments are parsed, before any file is read. The clip's quality gates
(:func:`.quality.clip_gates`) are printed; a failed gate means exit code 1 and nothing written
(with ``--keep-failed`` the clip is written anyway, exit code 1).
"""

from __future__ import annotations

import argparse
import math
import pickle
import sys
from pathlib import Path

from .cli import EXIT_GATES_FAILED, OneLineParser, fail, gate_table, rate_type
from .clip import DEFAULT_CONTACT_HEIGHT, DEFAULT_CONTACT_SPEED, MotionFormatError, save_clip
from .resample import POLICY_FPS

PROG = "python -m hybridmimic_rl.motion.importers_cli"


def _positive(option: str):
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
        if not (math.isfinite(v) and v > 0.0):
            raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
        return v

    parse.__name__ = option
    return parse


def build_parser() -> OneLineParser:
    from .importers import CSV_DEFAULT_FPS

    p = OneLineParser(prog=PROG, description="Import a motion file (CSV, GMR, mjlab npz, ours) as a T1 clip.")
    p.add_argument("input", type=Path, help="motion file (.csv, .pkl, .npz)")
    p.add_argument("output", type=Path, help="output clip (.npz)")
    p.add_argument("--format", choices=("csv", "gmr", "mjlab", "npz"), default=None)
    p.add_argument("--fps", type=rate_type("--fps"), default=None,
                   help=f"CSV frame rate (default {CSV_DEFAULT_FPS:g}); 1-1000 Hz")
    p.add_argument("--fps-out", type=rate_type("--fps-out"), default=POLICY_FPS,
                   help="output rate, 1-1000 Hz")
    p.add_argument("--joint-names", type=Path, default=None, help="text file with the joint column order")
    p.add_argument("--contact-height", type=_positive("--contact-height"), default=DEFAULT_CONTACT_HEIGHT)
    p.add_argument("--contact-speed", type=_positive("--contact-speed"), default=DEFAULT_CONTACT_SPEED)
    p.add_argument("--keep-failed", action="store_true",
                   help="write a clip that fails a quality gate anyway (to inspect it); exit code stays 1")
    return p


def main(argv: list[str] | None = None) -> int:
    """Import, print the gates, write (see the module docstring for exit codes)."""
    from .importers import import_motion, read_joint_names
    from .quality import clip_gates

    a = build_parser().parse_args(argv)
    if a.output.is_dir():
        return fail(PROG, f"{a.output}: output is a directory; give the .npz file to write")
    try:
        names = read_joint_names(a.joint_names) if a.joint_names else None
        clip = import_motion(a.input, fmt=a.format, fps=a.fps, joint_names=names, fps_out=a.fps_out,
                             contact_height=a.contact_height, contact_speed=a.contact_speed)
        gates = clip_gates(clip)
    except (MotionFormatError, OSError, ValueError, pickle.UnpicklingError) as e:
        return fail(PROG, e)
    print(f"{a.input}: {clip.num_frames} frames at {clip.fps:g} Hz ({clip.duration:.2f} s)")
    print(gate_table(gates, "quality gates:"))
    bad = [g for g in gates if not g.passed]
    why = "gates failed: " + "; ".join(g.shortfall() for g in bad)
    if bad and not a.keep_failed:
        print(f"{PROG}: {why} ({a.output} not written; --keep-failed writes it)", file=sys.stderr)
        return EXIT_GATES_FAILED
    try:
        save_clip(clip, a.output)
    except OSError as e:
        return fail(PROG, e)
    print(f"wrote {a.output}" + (" (gates failed, --keep-failed)" if bad else ""))
    if bad:
        print(f"{PROG}: {why}", file=sys.stderr)
        return EXIT_GATES_FAILED
    return 0


if __name__ == "__main__":
    sys.exit(main())
