"""`key=value` command-line overrides applied to (nested) dataclass / dict configs.

Types come from the dataclass field annotations (``typing.get_type_hints``); for plain dicts
the type of the value already there is used.  Unknown keys and values that do not parse as the
field's type raise :class:`OverrideError` naming the key, the value and the expected type.
"""

from __future__ import annotations

import dataclasses
import json
import types
import typing
from pathlib import Path
from typing import Any


class OverrideError(ValueError):
    """A command-line override names an unknown key or has a value of the wrong type."""


_TRUE = {"true", "1", "yes", "on"}
_FALSE = {"false", "0", "no", "off"}
_NONE = {"none", "null", "~"}


def parse_kv_args(argv: list[str]) -> dict[str, str]:
    """Split ``["a=1", "b.c=x"]`` into an ordered dict; a token without ``=`` is an error."""
    out: dict[str, str] = {}
    for tok in argv:
        if "=" not in tok or tok.startswith("="):
            raise OverrideError(f"override {tok!r} is not of the form key=value")
        key, value = tok.split("=", 1)
        key = key.strip().lstrip("-").replace("-", "_") if key.startswith("--") else key.strip()
        if key in out:
            raise OverrideError(f"override key {key!r} given twice")
        out[key] = value
    return out


def _split_list(text: str) -> list[str]:
    t = text.strip()
    if t.startswith(("[", "(")) and t.endswith(("]", ")")):
        t = t[1:-1]
    return [p.strip() for p in t.split(",") if p.strip() != ""]


def _is_union(tp: Any) -> bool:
    return typing.get_origin(tp) in (typing.Union, types.UnionType)


def parse_value(text: str, tp: Any, key: str) -> Any:
    """Parse ``text`` as type ``tp`` (bool/int/float/str/Path, Optional, Literal, list/tuple)."""
    err = OverrideError(f"override {key}={text!r}: expected a value of type {_type_name(tp)}")
    if tp is Any or tp is None:
        return _guess(text)
    if _is_union(tp):
        args = typing.get_args(tp)
        if type(None) in args and text.strip().lower() in _NONE:
            return None
        for a in args:
            if a is type(None):
                continue
            try:
                return parse_value(text, a, key)
            except OverrideError:
                continue
        raise err
    origin = typing.get_origin(tp)
    if origin is typing.Literal:
        for choice in typing.get_args(tp):
            if str(choice) == text:
                return choice
        raise OverrideError(f"override {key}={text!r}: expected one of {list(typing.get_args(tp))}")
    if origin in (list, tuple) or tp in (list, tuple):
        args = typing.get_args(tp)
        elem = args[0] if args else Any
        items = [parse_value(p, elem, key) for p in _split_list(text)]
        if origin is tuple and len(args) >= 2 and args[1] is not Ellipsis and len(items) != len(args):
            raise OverrideError(f"override {key}={text!r}: expected {len(args)} comma-separated values")
        return tuple(items) if (origin is tuple or tp is tuple) else items
    if origin is dict or tp is dict:
        try:
            v = json.loads(text)
        except json.JSONDecodeError as e:
            raise err from e
        if not isinstance(v, dict):
            raise err
        return v
    if tp is bool:
        low = text.strip().lower()
        if low in _TRUE:
            return True
        if low in _FALSE:
            return False
        raise err
    if tp is int:
        try:
            return int(text)
        except ValueError:
            try:
                f = float(text)
            except ValueError as e:
                raise err from e
            if not f.is_integer():
                raise err from None
            return int(f)
    if tp is float:
        try:
            return float(text)
        except ValueError as e:
            raise err from e
    if tp is str:
        return text
    if tp is Path:
        return Path(text)
    raise OverrideError(f"override {key}={text!r}: field type {_type_name(tp)} cannot be set from the CLI")


def _guess(text: str) -> Any:
    low = text.strip().lower()
    if low in _NONE:
        return None
    if low in ("true", "false"):
        return low == "true"
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return text


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", None) or str(tp).replace("typing.", "")


def _type_of_value(v: Any) -> Any:
    if v is None:
        return Any
    if isinstance(v, bool):
        return bool
    if isinstance(v, (list, tuple)):
        elem = _type_of_value(v[0]) if v else Any
        return list[elem] if isinstance(v, list) else tuple[elem, ...]
    if isinstance(v, (int, float, str, dict)):
        return float if isinstance(v, float) else type(v)
    return type(v)


def _field_types(obj: Any) -> dict[str, Any]:
    try:
        return typing.get_type_hints(type(obj))
    except Exception:  # unresolvable forward refs: fall back to the raw annotations
        return {f.name: f.type for f in dataclasses.fields(obj)}


def set_by_path(cfg: Any, path: str, text: str, full_key: str | None = None) -> Any:
    """Set ``cfg.<path>`` (dots walk nested dataclasses / dicts) from a string; returns the value."""
    key = full_key or path
    head, _, rest = path.partition(".")
    if dataclasses.is_dataclass(cfg) and not isinstance(cfg, type):
        names = {f.name for f in dataclasses.fields(cfg)}
        if head not in names:
            raise OverrideError(
                f"unknown override key {key!r}: {type(cfg).__name__} has no field {head!r} "
                f"(fields: {', '.join(sorted(names))})"
            )
        if rest:
            return set_by_path(getattr(cfg, head), rest, text, key)
        tp = _field_types(cfg).get(head, Any)
        cur = getattr(cfg, head)
        if dataclasses.is_dataclass(cur):
            raise OverrideError(f"override key {key!r} names a config section; set one of its fields")
        value = parse_value(text, tp, key)
        setattr(cfg, head, value)
        return value
    if isinstance(cfg, dict):
        if head not in cfg:
            raise OverrideError(
                f"unknown override key {key!r}: no entry {head!r} "
                f"(entries: {', '.join(sorted(map(str, cfg)))})"
            )
        if rest:
            return set_by_path(cfg[head], rest, text, key)
        cur = cfg[head]
        if isinstance(cur, dict) and "class_name" in cur:
            raise OverrideError(f"override key {key!r} names a config section; set one of its fields")
        value = parse_value(text, _type_of_value(cur), key)
        cfg[head] = value
        return value
    raise OverrideError(f"unknown override key {key!r}: {type(cfg).__name__} value has no field {head!r}")


def to_plain(obj: Any) -> Any:
    """A JSON-able copy of a config: dataclasses/dicts/lists/tuples/numpy/Path/classes → plain types."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, dict):
        return {str(k): to_plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_plain(v) for v in obj]
    if isinstance(obj, (bool, int, float, str)) or obj is None:
        return obj
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, type) or callable(obj):
        return f"{getattr(obj, '__module__', '?')}.{getattr(obj, '__qualname__', repr(obj))}"
    tolist = getattr(obj, "tolist", None)
    if tolist is not None:  # numpy arrays / scalars, torch tensors
        return tolist()
    return repr(obj)
