"""The house's checked habits: import layers, complexity, module size and types (ruff: test_style.py).

Each gate is also a tool: ``python tools/import_layers.py``, ``radon cc -s -n C ttc_sumo agents
ttc_sumo_cli``, ``mypy`` (its configuration is in pyproject.toml); ``make gates`` runs them all.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
import textwrap
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parents[1]
# the compiled numba kernels: long straight-line loops, kept close to the numpy oracle they match
KERNELS = ("ttc_sumo/kernels/ttc.py", "ttc_sumo/kernels/failsafe.py")
COMPLEXITY_PACKAGES = ("ttc_sumo", "agents", "ttc_sumo_cli")
SIZE_PACKAGES = ("ttc_sumo", "agents", "ttc_sumo_cli", "benchmarks", "tools", "scripts")
MAX_COMPLEXITY = 10
MAX_LINES = 500
MAX_LINES_ENV = 350  # ttc_sumo/envs/ramp_merge.py: the env composes, its parts live elsewhere


def _modules(packages: tuple[str, ...], exclude: tuple[str, ...] = ()) -> list[Path]:
    paths = (p for top in packages for p in sorted((ROOT / top).rglob("*.py")) if "__pycache__" not in p.parts)
    return [p for p in paths if p.relative_to(ROOT).as_posix() not in exclude]


def _load_tool(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(f"_tool_{name}", ROOT / "tools" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


# -- import layers --------------------------------------------------------------------------


def test_no_import_cycles_nor_upward_imports():
    found = _load_tool("import_layers").violations(ROOT)
    assert not found, f"{len(found)} import violation(s):\n" + "\n".join(found)


def _tree(root: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text))
    return root


def test_import_layers_finds_what_it_should(tmp_path):
    root = _tree(
        tmp_path,
        {
            "ttc_sumo/__init__.py": "from ttc_sumo.kernels import cache\n",
            "ttc_sumo/__main__.py": "from ttc_sumo.envs import env\n",  # an entry point: may import anything
            "ttc_sumo/registry.py": "from ttc_sumo import atomic_files\n",  # a leaf importing the other
            "ttc_sumo/atomic_files.py": "",
            "ttc_sumo/road/__init__.py": "",
            "ttc_sumo/road/a.py": """\
                from typing import TYPE_CHECKING
                from ..kernels import cache  # to the left: fine
                if TYPE_CHECKING:
                    from ..state.b import B  # still an import, up the layers
                """,
            "ttc_sumo/kernels/__init__.py": "",
            "ttc_sumo/kernels/cache.py": "import numpy\n",
            "ttc_sumo/state/__init__.py": "from . import b\n",  # the package's __init__ and b: a cycle
            "ttc_sumo/state/b.py": """\
                def later():
                    import ttc_sumo.state
                    from ttc_sumo import __version__  # the entry point, from below
                """,
            "ttc_sumo/envs/__init__.py": "",
            "ttc_sumo/envs/env.py": "from ttc_sumo.road.a import x\nfrom ttc_sumo.state import b\n",  # fine
            "ttc_sumo/extra.py": "",
            "agents/__init__.py": "",
            "agents/run.py": "import ttc_sumo.envs.env\nfrom ttc_reference import ttc\nfrom tests import helpers\n",
            "ttc_reference/__init__.py": "",
            "ttc_reference/ttc.py": "from ttc_sumo.road import a\n",
            "ttc_sumo_cli/__init__.py": "",
            "ttc_sumo_cli/__main__.py": "from benchmarks import bench\n",  # an entry point: exempt
            "benchmarks/bench.py": "import helper\nfrom agents.run import main\n",  # helper: its sibling
            "benchmarks/helper.py": "import tools.t\n",
            "tools/t.py": "",
            "scripts/safety/table.py": "from agents.run import main\nimport tools.t\n",  # a script: as tools
        },
    )
    tool = _load_tool("import_layers")
    found = tool.violations(root)
    cycles = [f for f in found if f.startswith("import cycle")]
    assert cycles == [
        "import cycle among 2 modules (ttc_sumo.state, ttc_sumo.state.b): ttc_sumo.state -> ttc_sumo.state.b -> "
        "ttc_sumo.state (ttc_sumo/state/__init__.py:1, ttc_sumo/state/b.py:2)"
    ]
    assert [f for f in found if f not in cycles] == [
        "ttc_sumo/extra.py:1: ttc_sumo.extra is in no layer of ttc_sumo (add 'extra' to TTC_SUMO_LAYERS)",
        "agents/run.py:2: upward import: agents.run imports ttc_reference.ttc: agents may import only ttc_sumo",
        "agents/run.py:3: upward import: agents.run imports tests: nothing imports tests",
        "benchmarks/helper.py:1: upward import: benchmarks.helper imports tools.t: benchmarks may import only "
        "agents, ttc_reference, ttc_sumo, ttc_sumo_cli",
        "scripts/safety/table.py:2: upward import: scripts.safety.table imports tools.t: scripts may import only "
        "agents, ttc_reference, ttc_sumo, ttc_sumo_cli",
        "ttc_sumo/registry.py:1: upward import: ttc_sumo.registry is a leaf (registry) and imports "
        "ttc_sumo.atomic_files (atomic_files)",
        "ttc_sumo/road/a.py:4: upward import: ttc_sumo.road.a (road) imports ttc_sumo.state.b (state), "
        "a layer not to its left",
        "ttc_sumo/state/b.py:3: upward import: ttc_sumo.state.b imports the entry point ttc_sumo",
    ]
    assert tool.main([str(root)]) == 1
    assert tool.main([str(_tree(tmp_path / "clean", {"ttc_sumo/__init__.py": ""}))]) == 0


# -- complexity and size --------------------------------------------------------------------


def test_complexity_at_most_10():
    radon = pytest.importorskip("radon.complexity", reason="radon is not installed: pip install -e '.[dev]'")
    from radon.visitors import Function

    over = []
    for path in _modules(COMPLEXITY_PACKAGES, exclude=KERNELS):
        for block in radon.add_inner_blocks(radon.cc_visit(path.read_text(encoding="utf-8"))):
            if isinstance(block, Function) and block.complexity > MAX_COMPLEXITY:
                over.append(f"{path.relative_to(ROOT)}:{block.lineno} {block.fullname} {block.complexity}")
    assert not over, f"cyclomatic complexity over {MAX_COMPLEXITY} (radon):\n" + "\n".join(sorted(over))


def test_module_sizes():
    too_long = []
    for path in _modules(SIZE_PACKAGES, exclude=KERNELS):
        rel = path.relative_to(ROOT).as_posix()
        limit = MAX_LINES_ENV if rel == "ttc_sumo/envs/ramp_merge.py" else MAX_LINES
        n = len(path.read_text(encoding="utf-8").splitlines())
        if n > limit:
            too_long.append(f"{rel}: {n} lines (at most {limit})")
    assert not too_long, "modules too long:\n" + "\n".join(too_long)


# -- types ----------------------------------------------------------------------------------


@pytest.mark.slow
def test_mypy_clean():
    if importlib.util.find_spec("mypy") is None:
        pytest.skip("mypy is not installed: pip install -e '.[dev]'")
    proc = subprocess.run([sys.executable, "-m", "mypy"], cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, f"mypy (configured in pyproject.toml) failed:\n{proc.stdout}{proc.stderr}"
