"""agents/ has no import cycle, lazy imports (inside functions) included."""

from __future__ import annotations

import ast
from pathlib import Path

AGENTS = Path(__file__).resolve().parents[2] / "agents"


def _imports(path: Path, modules: set[str]) -> set[str]:
    """The agents modules ``path`` imports anywhere (top level or inside a function)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module, *(f"{node.module}.{a.name}" for a in node.names)]
        for name in names:
            parts = name.split(".")
            if parts[0] == "agents" and len(parts) > 1 and parts[1] in modules:
                found.add(parts[1])
    return found - {path.stem}


def test_no_module_of_agents_imports_itself_back():
    modules = {p.stem for p in AGENTS.glob("*.py")}
    graph = {m: _imports(AGENTS / f"{m}.py", modules) for m in modules}
    for start in sorted(modules):
        seen, stack, via = set(), [start], {start: [start]}
        while stack:
            m = stack.pop()
            for dep in graph[m]:
                assert dep != start, f"import cycle: {' -> '.join([*via[m], start])}"
                if dep not in seen:
                    seen.add(dep)
                    via[dep] = [*via[m], dep]
                    stack.append(dep)
