"""Static import check: no import cycles between our modules, no import up the layers.

    python tools/import_layers.py        # one line per violation; exit 1 if there is any

Every ``import`` and ``from ... import`` statement of every module of the checked packages
counts: at the top level, inside functions and under ``if TYPE_CHECKING:``. Relative imports
are resolved, and ``from pkg import name`` is an import of the module ``pkg.name`` when that
module exists, else of ``pkg``. Only our own modules count; third-party ones are ignored.

Two kinds of violation are reported:

* **import cycles**: every strongly connected component of the module graph with more than
  one module (a package's ``__init__`` is a module like any other, so an ``__init__`` that
  imports a submodule importing the package is a cycle);
* **upward imports**: the top-level packages are ordered ``ttc_sumo`` < ``ttc_reference``,
  ``agents`` < ``ttc_sumo_cli`` < ``benchmarks``, ``tools``, ``scripts``; a package may import
  itself and the packages to its left (``ttc_reference`` and ``agents`` not each other), and
  nothing imports ``benchmarks``, ``tools``, ``scripts`` or ``tests``. Inside ``ttc_sumo`` the layers are
  :data:`TTC_SUMO_LAYERS`: a module may import modules of its own layer (its subpackage) and
  of the layers to its left; ``registry``, ``atomic_files``, ``version`` and ``config_errors``
  are leaves that import nothing of ours. ``ttc_sumo/__init__.py`` and every ``__main__.py`` are
  entry points: they may import anything (their cycles still count), and importing them is an
  import up to the top.

Standard library only, so that it runs before anything is installed.
"""

from __future__ import annotations

import ast
import sys
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from itertools import pairwise
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# the packages scanned, and the ones each may import besides itself
ALLOWED: dict[str, frozenset[str]] = {
    "ttc_sumo": frozenset(),
    "ttc_reference": frozenset({"ttc_sumo"}),
    "agents": frozenset({"ttc_sumo"}),
    "ttc_sumo_cli": frozenset({"ttc_sumo", "ttc_reference", "agents"}),
    "benchmarks": frozenset({"ttc_sumo", "ttc_reference", "agents", "ttc_sumo_cli"}),
    "tools": frozenset({"ttc_sumo", "ttc_reference", "agents", "ttc_sumo_cli"}),
    "scripts": frozenset({"ttc_sumo", "ttc_reference", "agents", "ttc_sumo_cli"}),
}
# ours but not scanned: importing them is always upward
UNSCANNED = frozenset({"tests"})
# ttc_sumo's layers, left to right (a tuple is one rank; its members may not import each other)
TTC_SUMO_LAYERS: tuple[tuple[str, ...], ...] = (
    ("registry", "atomic_files", "version", "config_errors"),
    ("kernels",),
    ("road",),
    ("sim",),
    ("state",),
    ("observations",),
    ("safety",),
    ("viz",),
    ("envs",),
)
_RANK = {name: rank for rank, names in enumerate(TTC_SUMO_LAYERS) for name in names}


@dataclass(frozen=True)
class Module:
    name: str  # dotted, e.g. ttc_sumo.envs.trace (a package's __init__ is the package's name)
    path: Path  # relative to the root
    is_package: bool  # an __init__.py
    in_script_dir: bool  # its directory has no __init__.py: run as a script, siblings importable

    @property
    def is_entry_point(self) -> bool:
        return self.name == "ttc_sumo" or self.path.name == "__main__.py"


@dataclass(frozen=True)
class Edge:
    importer: str
    target: str
    line: int


def discover(root: Path = ROOT) -> dict[str, Module]:
    """Every module of the scanned packages under ``root``, by dotted name."""
    modules: dict[str, Module] = {}
    for top in ALLOWED:
        for path in sorted((root / top).rglob("*.py")):
            if "__pycache__" in path.parts:
                continue
            rel = path.relative_to(root)
            parts = list(rel.with_suffix("").parts)
            is_package = parts[-1] == "__init__"
            if is_package:
                parts.pop()
            in_script_dir = not (path.parent / "__init__.py").exists()
            modules[".".join(parts)] = Module(".".join(parts), rel, is_package, in_script_dir)
    return modules


def _package_of(module: Module) -> str:
    return module.name if module.is_package else module.name.rpartition(".")[0]


def _relative_base(module: Module, level: int) -> str | None:
    """The package a ``from .`` (level 1), ``from ..`` (level 2)... import is relative to."""
    parts = _package_of(module).split(".")
    if level - 1 >= len(parts):
        return None
    return ".".join(parts[: len(parts) - (level - 1)])


def _ours(name: str, modules: dict[str, Module]) -> str | None:
    """The module of ours that importing ``name`` loads (the longest existing prefix), or None."""
    top = name.partition(".")[0]
    if top in UNSCANNED:
        return name
    if top not in ALLOWED:
        return None
    parts = name.split(".")
    while parts:
        candidate = ".".join(parts)
        if candidate in modules:
            return candidate
        parts.pop()
    return None


def _absolute(module: Module, name: str, modules: dict[str, Module]) -> str | None:
    """``import name`` from ``module``: a sibling script module first if ``module`` is a script."""
    if module.in_script_dir:
        sibling = f"{module.name.rpartition('.')[0]}.{name}".lstrip(".")
        if name.partition(".")[0] not in ALLOWED and sibling in modules:
            return sibling
    return _ours(name, modules)


def _from_targets(module: Module, node: ast.ImportFrom, modules: dict[str, Module]) -> Iterator[str | None]:
    if node.level:
        base = _relative_base(module, node.level)
        if base is None:
            return
        source = f"{base}.{node.module}" if node.module else base
    else:
        source = node.module or ""
    for alias in node.names:
        submodule = f"{source}.{alias.name}"
        if alias.name != "*" and submodule in modules:
            yield submodule
        elif node.level:
            yield _ours(source, modules)
        else:
            yield _absolute(module, source, modules)


def imports_of(module: Module, tree: ast.AST, modules: dict[str, Module]) -> list[Edge]:
    """The imports of ours in one module's syntax tree, each once per statement."""
    edges: list[Edge] = []
    for node in ast.walk(tree):
        targets: Iterable[str | None]
        if isinstance(node, ast.Import):
            targets = (_absolute(module, alias.name, modules) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            targets = _from_targets(module, node, modules)
        else:
            continue
        for target in dict.fromkeys(targets):
            if target is not None and target != module.name:
                edges.append(Edge(module.name, target, node.lineno))
    return sorted(edges, key=lambda e: (e.line, e.target))


def build_graph(root: Path = ROOT) -> tuple[dict[str, Module], list[Edge]]:
    modules = discover(root)
    edges: list[Edge] = []
    for module in modules.values():
        tree = ast.parse((root / module.path).read_text(encoding="utf-8"), filename=str(module.path))
        edges += imports_of(module, tree, modules)
    return modules, edges


# -- cycles -------------------------------------------------------------------------------


def strongly_connected(nodes: Iterable[str], successors: dict[str, list[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components (iterative), each sorted, in discovery order."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []
    for start in nodes:
        if start in index:
            continue
        work = [(start, iter(successors.get(start, ())))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            node, it = work[-1]
            nxt = next(it, None)
            if nxt is None:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    components.append(_pop_component(node, stack, on_stack))
            elif nxt not in index:
                index[nxt] = low[nxt] = len(index)
                stack.append(nxt)
                on_stack.add(nxt)
                work.append((nxt, iter(successors.get(nxt, ()))))
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
    return components


def _pop_component(node: str, stack: list[str], on_stack: set[str]) -> list[str]:
    component: list[str] = []
    while True:
        member = stack.pop()
        on_stack.discard(member)
        component.append(member)
        if member == node:
            return sorted(component)


def _one_cycle(component: list[str], successors: dict[str, list[str]]) -> list[str]:
    """A shortest cycle through the component's first module (breadth-first inside it)."""
    start, members = component[0], set(component)
    came_from: dict[str, str] = {}
    frontier = [start]
    while frontier:
        following: list[str] = []
        for node in frontier:
            for nxt in successors.get(node, ()):
                if nxt == start:
                    path = [node]
                    while path[-1] != start:
                        path.append(came_from[path[-1]])
                    return [*reversed(path), start]
                if nxt in members and nxt not in came_from:
                    came_from[nxt] = node
                    following.append(nxt)
        frontier = following
    return [start]  # pragma: no cover - a component of more than one module has a cycle


def cycle_violations(modules: dict[str, Module], edges: list[Edge]) -> list[str]:
    successors: dict[str, list[str]] = {}
    first_line: dict[tuple[str, str], int] = {}
    for e in edges:
        if e.target in modules:
            successors.setdefault(e.importer, []).append(e.target)
            first_line.setdefault((e.importer, e.target), e.line)
    out = []
    for component in strongly_connected(sorted(modules), successors):
        if len(component) < 2:
            continue
        cycle = _one_cycle(component, successors)
        where = ", ".join(f"{modules[a].path}:{first_line[a, b]}" for a, b in pairwise(cycle))
        out.append(
            f"import cycle among {len(component)} modules ({', '.join(component)}): {' -> '.join(cycle)} ({where})"
        )
    return out


# -- layers -------------------------------------------------------------------------------


def _layer(name: str) -> str | None:
    """A ttc_sumo module's layer (its subpackage or leaf module); None for an entry point."""
    parts = name.split(".")
    if len(parts) < 2 or parts[1] == "__main__":
        return None
    return parts[1]


def _ttc_sumo_violation(importer: str, target: str) -> str | None:
    """Why an import between two ttc_sumo modules goes up, or None if it does not."""
    mine, theirs = _layer(importer), _layer(target)
    if mine is None or mine not in _RANK:
        return None  # entry points are exempt; modules in no layer are reported on their own
    if theirs is None:
        return f"imports the entry point {target}"
    if theirs not in _RANK or mine == theirs:
        return None
    if _RANK[theirs] < _RANK[mine]:
        return None
    if _RANK[mine] == 0:
        return f"is a leaf ({mine}) and imports {target} ({theirs})"
    return f"({mine}) imports {target} ({theirs}), a layer not to its left"


def upward_violation(importer: Module, target: str) -> str | None:
    """Why one import goes up the layers, or None."""
    if importer.is_entry_point:
        return None
    mine, theirs = importer.name.partition(".")[0], target.partition(".")[0]
    if theirs in UNSCANNED:
        return f"imports {target}: nothing imports {theirs}"
    if mine == theirs:
        return _ttc_sumo_violation(importer.name, target) if mine == "ttc_sumo" else None
    if theirs not in ALLOWED[mine]:
        return f"imports {target}: {mine} may import only {', '.join(sorted(ALLOWED[mine])) or 'itself'}"
    return None


def upward_violations(modules: dict[str, Module], edges: list[Edge]) -> list[str]:
    out = []
    for name, module in sorted(modules.items()):
        layer = _layer(name)
        if name.startswith("ttc_sumo.") and layer is not None and layer not in _RANK:
            out.append(f"{module.path}:1: {name} is in no layer of ttc_sumo (add {layer!r} to TTC_SUMO_LAYERS)")
    for e in sorted(edges, key=lambda e: (str(modules[e.importer].path), e.line, e.target)):
        module = modules[e.importer]
        why = upward_violation(module, e.target)
        if why is not None:
            out.append(f"{module.path}:{e.line}: upward import: {e.importer} {why}")
    return out


def violations(root: Path = ROOT) -> list[str]:
    """Every cycle and upward import under ``root``, one line each (empty: all is well)."""
    modules, edges = build_graph(root)
    return cycle_violations(modules, edges) + upward_violations(modules, edges)


def main(argv: list[str] | None = None) -> int:
    root = Path(argv[0]) if argv else ROOT
    found = violations(root)
    for line in found:
        print(line)
    if found:
        print(f"{len(found)} import violation(s)", file=sys.stderr)
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
