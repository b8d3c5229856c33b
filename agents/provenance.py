"""Where a result came from, stamped by code into every result file this package writes for a
result table (held-out evaluations, stress runs): the code's commit and whether the tree was dirty,
library versions, the command, the machine and the wall time."""

from __future__ import annotations

import json
import os
import platform
import shlex
import subprocess
import sys
import time
from datetime import datetime, timezone
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

#: Distributions whose versions decide a result.
LIBRARIES = ("ttc-sumo", "eclipse-sumo", "libsumo", "torch", "stable-baselines3", "numpy", "gymnasium", "pettingzoo")


def code_state(root: Path | None = None) -> dict[str, Any]:
    """The git commit of the checkout the code runs from, and whether tracked files differ from it
    (``None`` for both outside a git checkout, e.g. an installed wheel)."""
    root = root or Path(__file__).resolve().parents[1]

    def git(*cmd: str) -> str | None:
        try:
            done = subprocess.run(["git", "-C", str(root), *cmd], capture_output=True, text=True, timeout=10)
        except (OSError, subprocess.SubprocessError):
            return None
        return done.stdout.strip() if done.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    status = git("status", "--porcelain", "--untracked-files=no") if commit else None
    return {"commit": commit, "dirty": None if status is None else bool(status)}


def libraries() -> dict[str, str | None]:
    out: dict[str, str | None] = {}
    for name in LIBRARIES:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


def provenance(started: float, argv: list[str] | None = None, command: str | None = None) -> dict[str, Any]:
    """The stamp of a result made by ``argv`` (default: this process's command line; ``command``:
    a description instead, e.g. in a worker process) since ``started`` (``time.time()``)."""
    argv = sys.argv if argv is None else argv
    return {
        **code_state(),
        "libraries": libraries(),
        "command": command if command is not None else (shlex.join([Path(argv[0]).name, *argv[1:]]) if argv else ""),
        "machine": {
            "host": platform.node(),
            "platform": platform.platform(),
            "python": platform.python_version(),
            "cpus": os.cpu_count(),
        },
        "started": datetime.fromtimestamp(started, timezone.utc).isoformat(timespec="seconds"),
        "wall_s": round(time.time() - started, 1),
    }


def write_provenance(out: Path, started: float, argv: list[str] | None = None) -> Path:
    """``out/provenance.json`` (atomically): the stamp of what was just written into ``out``."""
    from ttc_sumo.atomic_files import atomic_path

    path = out / "provenance.json"
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(provenance(started, argv), indent=1) + "\n")
    return path
