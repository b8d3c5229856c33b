"""Where the shipped data lives: the top-level ``scenarios/`` and ``sumo_nets/`` of the project.

Installed (``pip install``, also editable), they are the packages ``ttc_sumo.scenarios`` and
``ttc_sumo.sumo_nets`` (see ``pyproject.toml``); from a source checkout that was not installed
(``PYTHONPATH=. python -m ttc_sumo_cli ...``) they are found beside the ``ttc_sumo`` package.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

_CHECKOUT = Path(__file__).resolve().parents[2]


def shipped_dir(name: str) -> Path:
    """The directory of the shipped data ``name`` (``"scenarios"`` or ``"sumo_nets"``)."""
    try:
        return Path(str(resources.files(f"ttc_sumo.{name}")))
    except ModuleNotFoundError:
        path = _CHECKOUT / name
        if not path.is_dir():
            raise FileNotFoundError(f"the shipped {name}/ directory is missing (looked in {path})") from None
        return path
