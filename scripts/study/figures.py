"""What the study's figure scripts (frontier.py, thresholds_plot.py) share: which ``--out`` they may
write, and writing a figure atomically."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ttc_sumo.atomic_files import atomic_path


def check_out(parser: argparse.ArgumentParser, out: Path, default: Path, force: bool) -> None:
    """Refuse a directory, and an existing file unless ``force`` or it is the ``default`` (a
    figure the docs show, rebuilt from the committed result files)."""
    if out.is_dir():
        parser.error(f"--out {out} is a directory: name the PNG to write")
    if out.exists() and not force and out.resolve() != default.resolve():
        parser.error(f"--out {out} exists: pass --force to replace it")


def save(fig: Any, out: Path, dpi: int) -> Path:
    """Write ``fig`` to ``out`` as PNG (atomically: a reader never sees half a file) and close it."""
    import matplotlib.pyplot as plt

    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    plt.close(fig)
    return out
