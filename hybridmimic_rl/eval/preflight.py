"""Checks of the evaluation tools' inputs before any rollout runs or any file is written (issue 26).

``sim2sim`` (one checkpoint or ``--table``), ``track`` and ``scripts/plot_results.py`` run these
first, as ``train.py`` / ``play.py`` / ``export.py`` run :mod:`hybridmimic_rl.rl.preflight`: each
bad input is an :class:`~hybridmimic_rl.rl.preflight.InputError` whose message is one line naming
the option, the value and the problem; the command prints it on stderr with exit code 2.

* option parsing: :class:`EvalParser` (argparse's errors as one line, exit code 2);
* numbers: :func:`check_count` (an int in a range), :func:`check_real` (a finite float in a
  range);
* output paths: :func:`check_out_file` (a file to write: not a folder, its folder writable or
  creatable) and :func:`check_out_dir` (a folder to write into: not a file, writable or creatable,
  and each file it will receive not a folder). Nothing is created by a check;
* checkpoints: :func:`check_policy_checkpoint` (exists, loads with ``weights_only=True``, its
  actor's input and output sizes are those of its variant's observation and action layouts, its
  task is known): what ``export.py`` and ``play.py`` refuse, refused here before a rollout.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import NoReturn

from hybridmimic_rl.motion.cli import EXIT_BAD_INPUT, OneLineParser, one_line
from hybridmimic_rl.rl.preflight import InputError


class EvalParser(OneLineParser):
    """An ``ArgumentParser`` whose errors are one line ``<error_prog>: error: ...`` (exit code 2),
    the prefix every other error of the command has, while ``--help`` shows the full command."""

    def __init__(self, *args, error_prog: str, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.error_prog = error_prog

    def error(self, message: str) -> NoReturn:
        print(f"{self.error_prog}: error: {one_line(message)}", file=sys.stderr)
        raise SystemExit(EXIT_BAD_INPUT)


def check_count(value: object, option: str, lo: int = 1, hi: int | None = None) -> int:
    """``value`` is an int (not a bool) with ``lo <= value`` (``<= hi`` if given)."""
    if not isinstance(value, int) or isinstance(value, bool) or value < lo or (hi is not None and value > hi):
        bound = f">= {lo}" if hi is None else f"between {lo} and {hi}"
        raise InputError(f"{option} must be an int {bound}, got {value!r}")
    return value


def check_real(
    value: object, option: str, lo: float | None = None, hi: float | None = None, lo_open: bool = False,
    hi_open: bool = False,
) -> float:  # fmt: skip
    """``value`` is a finite number in ``[lo, hi]`` (``lo_open`` / ``hi_open``: that end excluded)."""
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(f"{option} must be a number, got {value!r}") from None
    bad = not math.isfinite(x)
    bad |= lo is not None and (x <= lo if lo_open else x < lo)
    bad |= hi is not None and (x >= hi if hi_open else x > hi)
    if bad:
        left = "" if lo is None else ("(" if lo_open else "[") + f"{lo:g}"
        right = "" if hi is None else f"{hi:g}" + (")" if hi_open else "]")
        where = (
            f"in {left}, {right}" if lo is not None and hi is not None
            else (f"> {lo:g}" if lo_open else f">= {lo:g}") if lo is not None
            else (f"< {hi:g}" if hi_open else f"<= {hi:g}") if hi is not None
            else "finite"
        )  # fmt: skip
        raise InputError(f"{option} must be a finite number {where}, got {value!r}")
    return x


def _writable_base(path: Path, option: str) -> None:
    """The nearest existing ancestor of ``path`` (the folder a write would create from) is a
    writable folder."""
    base = path.parent
    while not base.exists():
        if base == base.parent:
            break
        base = base.parent
    if base.exists() and not base.is_dir():
        raise InputError(f"{option} {path}: {base} is a file, not a folder")
    if not os.access(base, os.W_OK | os.X_OK):
        raise InputError(f"{option} {path}: folder {base} is not writable")


def check_out_file(path: str | Path, option: str) -> Path:
    """A file the command will write: not an existing folder (or other non-file), writable if it
    exists, and its folder writable or creatable. Creates nothing."""
    p = Path(path).expanduser()
    if p.is_dir():
        raise InputError(f"{option} {p}: is a folder; give a file name (e.g. {p / 'report.json'})")
    if p.exists() and not p.is_file():
        raise InputError(f"{option} {p}: exists and is not a regular file")
    if p.exists() and not os.access(p, os.W_OK):
        raise InputError(f"{option} {p}: the file is not writable")
    _writable_base(p, option)
    return p


def check_out_dir(path: str | Path, option: str, files: Iterable[str] = ()) -> Path:
    """A folder the command will write ``files`` into: not an existing file, writable if it exists
    (else creatable), and none of ``files`` an existing folder. Creates nothing."""
    p = Path(path).expanduser()
    if p.exists() and not p.is_dir():
        raise InputError(f"{option} {p}: is a file, not a folder")
    if p.is_dir():
        if not os.access(p, os.W_OK | os.X_OK):
            raise InputError(f"{option} {p}: the folder is not writable")
    else:
        _writable_base(p / "x", option)
    for name in files:
        f = p / name
        if f.exists() and not f.is_file():
            raise InputError(f"{option} {p}: {f} exists and is not a file (it would be overwritten)")
    return p


def check_policy_checkpoint(path: str | Path, option: str = "--checkpoint") -> tuple[dict, dict]:
    """``(checkpoint, deploy metadata)`` of a checkpoint the evaluation can run: it exists, loads
    safely, its actor's input and output sizes match its variant's layouts
    (:func:`~hybridmimic_rl.rl.export.deploy_metadata` checks both), and its task is registered
    (the Play twin the training-side rollout needs). Every failure is one :class:`InputError`."""
    import tasks
    from hybridmimic_rl.rl.checkpoint import CheckpointError, base_task, load_checkpoint
    from hybridmimic_rl.rl.export import deploy_metadata

    p = Path(path).expanduser()
    try:
        ckpt = load_checkpoint(p)  # its messages name the file
    except CheckpointError as e:
        raise InputError(str(e)) from None
    try:
        meta = deploy_metadata(ckpt)
    except CheckpointError as e:
        raise InputError(f"checkpoint {p}: {e}") from None
    except (KeyError, TypeError, ValueError) as e:  # an unknown variant, malformed infos
        raise InputError(f"{option} {p}: its metadata cannot describe a policy: {e}") from None
    task = base_task(str(ckpt["infos"]["task_id"]))
    try:
        tasks.task_spec(task)
    except tasks.UnknownTaskError as e:
        ext = list(ckpt["infos"].get("ext_modules") or [])
        hint = f"; the run registered it with ext={','.join(ext)}: pass --import {' --import '.join(ext)}"
        raise InputError(f"checkpoint {p}: task {task!r}: {e}{hint if ext else ''}") from None
    return ckpt, meta
