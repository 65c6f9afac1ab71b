"""The package's layers: every import (function-level included) goes down the data path.

Each top-level part of the package has a layer (docs/architecture.md draws them); a module
may import its own layer and those below, never above, and no two modules may import each
other, directly or around a cycle. The package root is the public catalogue: it sits on
top and no module imports it (``rotortune._version`` holds the version).
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "rotortune"

#: layer of each top-level part, bottom (0) to top
LAYERS = {
    "_version": 0, "core": 0,
    "bench": 1, "logs": 1,
    "propulsion": 2,
    "airframe": 3,
    "firmware": 4,
    "control": 5,
    "dynamics": 6,
    "sim": 7,
    "tuning": 8, "verify": 8,
    "export": 9, "report": 9, "campaign": 9,
    "pipeline": 10, "ui": 10,  # ui: the live tuning page, beside the pipelines
    "cli": 11, "__main__": 11, "": 12,  # "": the package root, the public catalogue
}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def is_module(name: str) -> bool:
    rel = Path(*name.split("."))
    return (PACKAGE.parent / rel.with_suffix(".py")).exists() or \
        (PACKAGE.parent / rel / "__init__.py").exists()


def imports(path: Path) -> list[tuple[str, int]]:
    """(imported rotortune module, line) of every import in a file, nested ones included;
    ``from package import submodule`` counts as importing the submodule."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found += [(a.name, node.lineno) for a in node.names if a.name.startswith("rotortune")]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "rotortune":
                continue
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                found.append((sub if is_module(sub) else target, node.lineno))
    return found


def layer(module: str) -> int:
    part = module.split(".")[1] if "." in module else ""
    if part not in LAYERS:
        raise AssertionError(f"{module}: its part '{part}' has no layer in LAYERS")
    return LAYERS[part]


def runs(importer: str, target: str) -> list[str]:
    """The modules importing `target` runs: the target and the ``__init__`` of each package
    above it, less the importer's own packages (already running when it imports)."""
    own = {importer.rsplit(".", k)[0] for k in range(importer.count(".") + 1)}
    parts = target.split(".")
    packages = [".".join(parts[:k]) for k in range(2, len(parts))]
    return [p for p in packages if p not in own] + [target]


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}
GRAPH = {m: sorted({r for t, _ in imports(p) for r in runs(m, t) if r != m})
         for m, p in MODULES.items()}


def test_every_part_has_a_layer():
    for m in MODULES:
        layer(m)


def upward(module: str, targets: list[tuple[str, int]]) -> list[str]:
    """The imports of `module` that reach a higher layer (or the package root)."""
    return [f"line {line}: {target} (layer {layer(target)})" for target, line in targets
            if target != "rotortune._version" and (target == "rotortune" or
                                                    layer(target) > layer(module))]


def find_cycles(graph: dict[str, list[str]]) -> list[str]:
    """Every import cycle found by a depth-first walk, as ``a -> b -> a``."""
    state: dict[str, int] = {}
    cycles = []

    def visit(m: str, stack: list[str]) -> None:
        state[m] = 1
        for t in graph.get(m, []):
            if t not in graph:
                continue
            if state.get(t) == 1:
                cycles.append(" -> ".join(stack[stack.index(t):] + [t]))
            elif t not in state:
                visit(t, stack + [t])
        state[m] = 2

    for m in graph:
        if m not in state:
            visit(m, [m])
    return cycles


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_go_down(module):
    found = upward(module, imports(MODULES[module]))
    assert not found, f"{module} (layer {layer(module)}) imports upward: {found}"


def test_no_cycles():
    """No module reaches itself through its imports, counting the package ``__init__`` files
    an import runs (``rotortune.firmware.params`` runs ``rotortune.firmware``, which imports
    its submodules)."""
    cycles = find_cycles(GRAPH)
    assert not cycles, "import cycles:\n" + "\n".join(cycles)


def test_the_checks_can_fail():
    """The checker finds a function-level import, flags an upward one and a cycle."""
    nested = imports(MODULES["rotortune.sim.trajectory"])  # Trajectory.plot imports figures
    assert any(t == "rotortune.sim.figures" for t, _ in nested)
    assert upward("rotortune.core.errors", [("rotortune.sim.run", 3)])
    assert upward("rotortune.sim.run", [("rotortune", 3)])  # the root catalogue
    assert not upward("rotortune.sim.run", [("rotortune.core.errors", 3)])
    assert find_cycles({"a": ["b"], "b": ["c"], "c": ["a"]}) == ["a -> b -> c -> a"]
    assert runs("rotortune.airframe.vehicle", "rotortune.firmware.px4") == [
        "rotortune.firmware", "rotortune.firmware.px4"]
    assert runs("rotortune.firmware.derive", "rotortune.firmware.px4") == [
        "rotortune.firmware.px4"]
    assert not find_cycles({"a": ["b"], "b": []})
