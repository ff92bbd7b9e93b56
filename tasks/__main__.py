"""``python -m tasks [--import MODULE] [--clips]``: print every registered task id, one a line
(``--clips``: each with the clip it tracks, ``id<TAB>motion``)."""

from __future__ import annotations

import argparse
import sys

import tasks


def main(argv: list[str] | None = None) -> int:
    """List the task ids (after importing the ``--import`` modules); exit 2 on a bad module."""
    p = argparse.ArgumentParser(prog="python -m tasks", description=__doc__.split("\n")[0])
    p.add_argument(
        "--import", dest="imports", action="append", default=[], metavar="MODULE",
        help="import a module that registers tasks first (dotted name or .py path; repeatable)",
    )  # fmt: skip
    p.add_argument("--clips", action="store_true", help="print each id's clip (env.command.motion)")
    a = p.parse_args(argv)
    try:
        tasks.import_modules(a.imports)
    except tasks.TaskRegistrationError as e:
        p.error(str(e))
    for task_id in tasks.list_tasks():
        if a.clips:
            print(f"{task_id}\t{tasks.get_cfgs(task_id)[0].command.motion}")
        else:
            print(task_id)
    return 0


if __name__ == "__main__":
    sys.exit(main())
