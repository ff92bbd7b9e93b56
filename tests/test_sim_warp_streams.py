"""One Warp wrapper per torch CUDA stream for the whole process (``sim.warp_backend.warp_stream_of``).

Warp's stream registry is keyed by the raw CUDA handle, and ``wp.Stream.__del__`` of *any*
wrapper of a handle removes the key (warp/native/warp.cu: ``wp_cuda_stream_unregister``); a
temporary wrapper made during the whole-step graph's warm-up therefore made the later
``wp.capture_begin`` on the same stream fail with "Warp error: unknown stream" (H200,
2026-12-24). These CPU tests pin the two properties the fix rests on: the cache returns one
object per stream, and no other code creates wrappers."""

from __future__ import annotations

import ast
from pathlib import Path
from types import SimpleNamespace

from hybridmimic_rl.sim import warp_backend

ROOT = Path(__file__).resolve().parents[1]


def fake_stream(handle: int, index: int = 0):
    return SimpleNamespace(cuda_stream=handle, device=SimpleNamespace(index=index))


def test_one_wrapper_per_stream(monkeypatch):
    made = []

    def stream_from_torch(s):
        made.append(s.cuda_stream)
        return object()  # a fresh wrapper each call, as warp's own function makes

    monkeypatch.setattr(warp_backend.wp, "stream_from_torch", stream_from_torch)
    monkeypatch.setattr(warp_backend, "_WARP_STREAMS", {})
    a = warp_backend.warp_stream_of(fake_stream(0xA0))
    b = warp_backend.warp_stream_of(fake_stream(0xA0))  # another torch object, same stream
    c = warp_backend.warp_stream_of(fake_stream(0xB0))
    d = warp_backend.warp_stream_of(fake_stream(0xA0, index=1))  # same handle value, other device
    assert a is b and a is not c and d is not a
    assert made == [0xA0, 0xB0, 0xA0]
    assert warp_backend.warp_stream_of(fake_stream(0xB0)) is c  # kept alive: never made again


def calls_of(path: Path, name: str) -> list[tuple[str, int]]:
    """(innermost enclosing function or ``<module>``, line) of every use of attribute/name ``name``."""
    tree = ast.parse(path.read_text(), filename=str(path))
    out = []

    def visit(node: ast.AST, fn: str) -> None:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            fn = node.name
        if (isinstance(node, ast.Attribute) and node.attr == name) or (
            isinstance(node, ast.Name) and node.id == name
        ):
            out.append((fn, node.lineno))
        for child in ast.iter_child_nodes(node):
            visit(child, fn)

    visit(tree, "<module>")
    return out


def test_no_other_code_makes_warp_stream_wrappers():
    """Only ``warp_stream_of`` may call ``wp.stream_from_torch`` or ``wp.Stream(...)``."""
    sources = [
        p
        for top in ("hybridmimic_rl", "tasks", "robots", "bench", "scripts")
        for p in (ROOT / top).rglob("*.py")
    ]
    sources += [ROOT / f for f in ("train.py", "play.py", "export.py")]
    offenders = []
    for path in sources:
        lines = path.read_text().splitlines()
        for name in ("stream_from_torch", "Stream"):
            for fn, line in calls_of(path, name):
                text = lines[line - 1]
                if name == "Stream" and "wp.Stream(" not in text and "warp.Stream(" not in text:
                    continue  # torch.cuda.Stream, annotations: not Warp wrappers being made
                if path.name == "warp_backend.py" and fn == "warp_stream_of":
                    continue
                offenders.append(f"{path.relative_to(ROOT)}:{line} ({fn})")
    assert not offenders, "Warp stream wrappers made outside warp_stream_of: " + ", ".join(offenders)
