"""Say once, before it happens, that the compiled kernels are being compiled.

The TTC, SCS and shield kernels are numba functions with ``cache=True``: their first call on a
machine compiles them (~5 s each module, once), later processes load them from ``__pycache__``.
Without a word that first pause looks like a hang.
"""

from __future__ import annotations

import logging
from pathlib import Path

log = logging.getLogger(__name__)
_announced = False


def _cached(module_file: str) -> bool:
    """Whether numba's cache beside ``module_file`` has index files for it."""
    path = Path(module_file)
    return any((path.parent / "__pycache__").glob(f"{path.stem}.*.nbi"))


def announce_first_compilation(*module_files: str) -> None:
    """Log once per process if any of these kernel modules has no compiled cache yet."""
    global _announced
    if _announced:
        return
    missing = [Path(f).stem for f in module_files if not _cached(f)]
    if missing:
        _announced = True
        log.info("first use on this machine: compiling the %s kernels (numba, ~5 s once; cached)", ", ".join(missing))
