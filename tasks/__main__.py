"""``python -m tasks [--import MODULE] [--clips]``: print every registered task id, one a line
(``--clips``: each with the clip it tracks, ``id<TAB>motion``).

Errors are one line on stderr with exit code 2: a bad ``--import`` module, a task whose config
cannot be built, and a bad ``$HYBRIDMIMIC_CLIPS`` folder (found while ``import tasks`` registers
the library, before this module runs: :func:`tasks.registry.register_library_at_import`).
"""

from __future__ import annotations

import os
import sys

import tasks
from hybridmimic_rl.motion.cli import OneLineParser


def main(argv: list[str] | None = None) -> int:
    """List the task ids (after importing the ``--import`` modules); exit 2 on a bad module."""
    p = OneLineParser(prog="python -m tasks", description=__doc__.split("\n")[0])
    p.add_argument(
        "--import", dest="imports", action="append", default=[], metavar="MODULE",
        help="import a module that registers tasks first (dotted name or .py path; repeatable)",
    )  # fmt: skip
    p.add_argument("--clips", action="store_true", help="print each id's clip (env.command.motion)")
    a = p.parse_args(argv)
    try:
        tasks.import_modules(a.imports)
        lines = [
            f"{task_id}\t{tasks.get_cfgs(task_id)[0].command.motion}" if a.clips else task_id
            for task_id in tasks.list_tasks()
        ]
    except ValueError as e:  # TaskRegistrationError, a config entry point that fails
        p.error(str(e))
    try:
        for line in lines:
            print(line)
        sys.stdout.flush()
    except BrokenPipeError:  # `python -m tasks | head`: the reader stopped, not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0


if __name__ == "__main__":
    sys.exit(main())
