"""Where a result came from, stamped by code into every result file this package writes for a
result table (held-out evaluations, stress runs): the code's commit and whether the tree was dirty,
library versions, the command, the machine and the wall time."""

from __future__ import annotations

import argparse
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


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``; else what :mod:`platform` says): float results of
    the same code and seed may differ between CPUs (vector instruction sets)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def training_session(from_timesteps: int) -> dict[str, Any]:
    """One ``train`` invocation of a run, as its ``config.json`` records it: where it started
    (0, or the checkpoint it resumed from), the code and the machine. A resumed run is not
    bit-identical to one trained in one go (the episodes in flight at the checkpoint are dropped
    and the random generators restart), so a run's sessions say whether it was resumed."""
    return {
        "from_timesteps": from_timesteps,
        **code_state(),
        "host": platform.node(),
        "cpu": cpu_model(),
        "started": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }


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
            "cpu": cpu_model(),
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


def check_result_file(parser: argparse.ArgumentParser, out: Path, force: bool) -> None:
    """Refuse, in one line naming ``--out`` (exit 2), a result file that is a directory or that
    exists without ``--force``: a result is never overwritten by default."""
    if out.is_dir():
        parser.error(f"--out {out} is a directory: give a file name")
    if out.exists() and not force:
        parser.error(f"--out {out} exists: pass --force to replace it")
