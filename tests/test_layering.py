"""The import layering (docs/INTERFACES.md): each layer imports only layers below it, nothing below
``rl/`` imports ``rl/``, ``eval/`` imports no command-line module, and no module imports a private
name (``_x``) of another package. Imports inside functions count too (read with ``ast``)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# layer of each package (a module may import its own package and lower layers only)
LAYER = {
    "hybridmimic_rl": 0,  # the top package itself (its __init__: the version only)
    "robots": 0,
    "hybridmimic_rl.math": 0,
    "hybridmimic_rl.sim": 1,
    "hybridmimic_rl.control": 1,
    "hybridmimic_rl.motion": 1,
    "hybridmimic_rl.viz": 1,
    "hybridmimic_rl.envs": 2,
    "tasks": 3,
    "hybridmimic_rl.rl": 4,
    "hybridmimic_rl.eval": 5,
}
CLI_MODULES = {"train", "play", "export", "hybridmimic_rl.rl.train_cli", "hybridmimic_rl.rl.play_cli"}


def package_of(module: str) -> str | None:
    for pkg in sorted(LAYER, key=len, reverse=True):
        if module == pkg or (module.startswith(pkg + ".") and pkg != "hybridmimic_rl"):
            return pkg
    return None


def modules() -> dict[str, Path]:
    out = {}
    for top in ("hybridmimic_rl", "tasks", "robots"):
        for path in (ROOT / top).rglob("*.py"):
            rel = path.relative_to(ROOT).with_suffix("")
            parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
            out[".".join(parts)] = path
    return out


def imports(module: str, path: Path) -> list[tuple[str, list[str], int]]:
    """``(imported module, imported names, line)`` of every import statement, relative ones resolved."""
    is_pkg = path.name == "__init__.py"
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [(a.name, [], node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = module.split(".") if is_pkg else module.split(".")[:-1]
                anchor = anchor[: len(anchor) - (node.level - 1)]
                base = ".".join(anchor + ([base] if base else []))
            out.append((base, [a.name for a in node.names], node.lineno))
    return out


MODULES = modules()


@pytest.mark.parametrize("module", sorted(MODULES))
def test_module_respects_the_layering(module):
    path, own = MODULES[module], package_of(module)
    assert own is not None, f"{module}: not in a known layer"
    for target, names, line in imports(module, path):
        where = f"{path.relative_to(ROOT)}:{line} imports {target}"
        dep = package_of(target)
        if dep is not None and dep != own:
            assert LAYER[dep] <= LAYER[own], f"{where}: layer {dep} is above {own}"
            assert not any(n.startswith("_") for n in names), f"{where}: a private name {names}"
        if own == "hybridmimic_rl.eval":
            assert target not in CLI_MODULES, f"{where}: eval/ must not import a command-line module"


def test_the_checks_see_a_violation(tmp_path):
    """The reader resolves relative imports and finds imports inside functions."""
    f = tmp_path / "mod.py"
    f.write_text("def g():\n    from ..rl.train_cli import _x\n")
    assert imports("hybridmimic_rl.envs.mod", f) == [("hybridmimic_rl.rl.train_cli", ["_x"], 2)]
