"""Importing a user's task module before a task is looked up (``train.py ext=MODULE``,
``play.py --import MODULE``, ``python -m tasks --import MODULE``).

A module is named either as an importable dotted name (``my_pkg.tasks``: on ``PYTHONPATH`` or
installed) or as the path of a ``.py`` file (``path/to/my_tasks.py``: imported as module
``my_tasks``). Importing it runs its ``tasks.register_task`` / ``tasks.register_clip_folder`` /
``gymnasium.register`` calls.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from collections.abc import Iterable
from pathlib import Path
from types import ModuleType

from .clips import TaskRegistrationError


def split_modules(text: str) -> list[str]:
    """``"a,b"`` / ``"[a, b]"`` -> ``["a", "b"]`` (the ``ext=`` value)."""
    t = text.strip()
    if t[:1] in "[(" and t[-1:] in "])":
        t = t[1:-1]
    names = [p.strip() for p in t.split(",") if p.strip()]
    if not names:
        raise TaskRegistrationError(f"ext={text!r} names no module")
    return names


def _import_file(path: Path) -> ModuleType:
    name = path.stem
    loaded = sys.modules.get(name)
    if loaded is not None and Path(getattr(loaded, "__file__", "") or "").resolve() == path:
        return loaded
    if loaded is not None:
        raise TaskRegistrationError(
            f"cannot import {str(path)!r} as module {name!r}: a module of that name is already "
            f"loaded from {getattr(loaded, '__file__', None)!r}; rename the file"
        )
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise TaskRegistrationError(f"cannot import {str(path)!r}: not a Python module")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module


def import_module(name: str) -> ModuleType:
    """Import one module by dotted name or ``.py`` path (errors name it and say how to fix it)."""
    if not isinstance(name, str) or not name.strip():
        raise TaskRegistrationError(f"module to import must be a non-empty string, got {name!r}")
    name = name.strip()
    if name.endswith(".py"):
        path = Path(name).expanduser()
        if not path.is_file():
            raise TaskRegistrationError(f"cannot import {name!r}: no such file")
        return _import_file(path.resolve())
    try:
        return importlib.import_module(name)
    except ImportError as e:
        raise TaskRegistrationError(
            f"cannot import {name!r}: {e} (put its folder on PYTHONPATH, or give the file: "
            "ext=path/to/module.py)"
        ) from e


def import_modules(names: str | Iterable[str]) -> list[ModuleType]:
    """Import each module (a comma-separated string or an iterable of names / paths), in order."""
    items = split_modules(names) if isinstance(names, str) else list(names)
    return [import_module(n) for n in items]
