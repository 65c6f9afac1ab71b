"""The package's layers: every import (function-level included) goes down the data path.

Each top-level part of the package has a layer (docs/architecture.md draws them); a module
may import its own layer and those below, never above, and no two modules may import each
other, directly or around a cycle. The package root is the public catalogue: it sits on
top and no module imports it (``rotortune._version`` holds the version). A module imports
the package's modules at its top; inside a function only to defer one of `DEFERRED`.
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

#: the modules that load a slow or optional package at their top, with the package and why
#: it is deferred: a function may import one of them, or a module whose top-level imports
#: reach one, when its own module does not load it already
DEFERRED = {
    "rotortune.campaign.cluster": ("distributed", "Dask, about 0.4 s: only a campaign flown "
                                   "on a cluster needs it"),
    "rotortune.ui.server": ("starlette", "Starlette and uvicorn, the optional ui extra"),
}
#: function-level imports kept for the order of loading, not its cost: (module, imported)
ORDERED = {
    ("rotortune.campaign.cluster", "rotortune.campaign.check"):
        "a Dask worker sets WORKER_ENV before numba loads: numba reads NUMBA_NUM_THREADS "
        "on its first import",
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
    return [(t, line) for t, line, _ in placed_imports(path) if t.startswith("rotortune")]


def placed_imports(path: Path, source: str | None = None) -> list[tuple[str, int, str]]:
    """(imported module, line, where) of every import in a file (`source`: its text, else
    read), where is "module" (runs on import: the top, its if/try blocks, class bodies),
    "function" (inside a function) or "typing" (an ``if TYPE_CHECKING:`` block). Only
    rotortune modules, except at module level, where every import is given."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    tree = ast.parse(source if source is not None else path.read_text(encoding="utf-8"))
    where: dict[int, str] = {}

    def mark(node: ast.AST, place: str) -> None:
        for child in ast.iter_child_nodes(node):
            inner = place
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                inner = "function"
            elif (isinstance(child, ast.If) and place == "module"
                  and "TYPE_CHECKING" in ast.unparse(child.test)):
                inner = "typing"
            where[id(child)] = inner
            mark(child, inner)

    mark(tree, "module")
    found = []
    for node in ast.walk(tree):
        place = where.get(id(node), "module")
        if isinstance(node, ast.Import):
            found += [(a.name, node.lineno, place) for a in node.names
                      if a.name.startswith("rotortune") or place == "module"]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "rotortune":
                if place == "module":
                    found.append((target, node.lineno, place))
                continue
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                found.append((sub if is_module(sub) else target, node.lineno, place))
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
#: what importing each module runs at once: its module-level imports, package files included
TOP = {m: sorted({r for t, _, where in placed_imports(p) if where == "module"
                  and t.startswith("rotortune") for r in runs(m, t) if r != m})
       for m, p in MODULES.items()}


def loads(module: str, graph: dict[str, list[str]] | None = None) -> set[str]:
    """Every rotortune module that importing `module` runs (itself included)."""
    graph = TOP if graph is None else graph
    seen, todo = set(), [module]
    while todo:
        m = todo.pop()
        if m not in seen:
            seen.add(m)
            todo += graph.get(m, [])
    return seen


def needless_deferrals(module: str, found: list[tuple[str, int, str]],
                       graph: dict[str, list[str]] | None = None) -> list[str]:
    """The function-level imports of `module` that defer none of `DEFERRED` (the module
    loads it already, or the imported module does not) and are not in `ORDERED`."""
    mine = loads(module, graph)
    return [f"line {line}: {target}" for target, line, where in found
            if where == "function" and (module, target) not in ORDERED
            and not (set(DEFERRED) & loads(target, graph)) - mine]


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


@pytest.mark.parametrize("module", sorted(MODULES))
def test_function_level_imports_defer_a_slow_or_optional_package(module):
    found = needless_deferrals(module, placed_imports(MODULES[module]))
    assert not found, (f"{module}: import these at the top (a function-level import only "
                       f"defers one of DEFERRED): {found}")


def test_the_deferred_modules_load_what_they_are_named_for():
    """Each entry of `DEFERRED` imports its package at module level (else nothing heavy is
    deferred by it); each of `ORDERED` is still a function-level import."""
    for module, (package, _) in DEFERRED.items():
        top = {t for t, _, where in placed_imports(MODULES[module]) if where == "module"}
        assert any(t == package or t.startswith(package + ".") for t in top), module
    for module, target in ORDERED:
        assert (target, "function") in {(t, w) for t, _, w in placed_imports(MODULES[module])}


def test_no_cycles():
    """No module reaches itself through its imports, counting the package ``__init__`` files
    an import runs (``rotortune.firmware.params`` runs ``rotortune.firmware``, which imports
    its submodules)."""
    cycles = find_cycles(GRAPH)
    assert not cycles, "import cycles:\n" + "\n".join(cycles)


def test_the_checks_can_fail():
    """The checker finds a function-level import, flags an upward one, a needless deferral
    and a cycle."""
    source = ("from rotortune.sim.run import simulate\n"
              "if TYPE_CHECKING:\n    from rotortune.sim.trajectory import Trajectory\n"
              "class Run:\n    from rotortune.sim import costs\n"
              "    def plot(self):\n        from rotortune.sim.figures import figure\n"
              "        from rotortune.tuning import margins\n")
    found = placed_imports(MODULES["rotortune.sim.run"], source)
    assert found == [("rotortune.sim.run", 1, "module"),
                     ("rotortune.sim.trajectory", 3, "typing"),
                     ("rotortune.sim.costs", 5, "module"),
                     ("rotortune.sim.figures", 7, "function"),
                     ("rotortune.tuning.margins", 8, "function")]
    graph = {"rotortune.tuning.margins": ["rotortune.ui.server"],  # as if it loaded the ui
             "rotortune.export": [], "rotortune.ui.session": ["rotortune.tuning.margins"]}
    assert needless_deferrals("rotortune.export", found, graph) == [
        "line 7: rotortune.sim.figures"]
    assert needless_deferrals("rotortune.ui.session", found, graph) == [
        "line 7: rotortune.sim.figures", "line 8: rotortune.tuning.margins"]  # loads it
    assert upward("rotortune.core.errors", [("rotortune.sim.run", 3)])
    assert upward("rotortune.sim.run", [("rotortune", 3)])  # the root catalogue
    assert not upward("rotortune.sim.run", [("rotortune.core.errors", 3)])
    assert find_cycles({"a": ["b"], "b": ["c"], "c": ["a"]}) == ["a -> b -> c -> a"]
    assert runs("rotortune.airframe.vehicle", "rotortune.firmware.px4") == [
        "rotortune.firmware", "rotortune.firmware.px4"]
    assert runs("rotortune.firmware.derive", "rotortune.firmware.px4") == [
        "rotortune.firmware.px4"]
    assert not find_cycles({"a": ["b"], "b": []})
