"""Model zips on disk, shared by :mod:`agents.ppo` and :mod:`agents.controller`: finding one
(a zip or a training run directory) and the training config it carries.

Only the standard library: reading a model's config needs neither torch nor SB3.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

#: The member of a model zip that holds its training config (SB3 ignores it: it loads ``data``
#: and the ``.pth`` members only).
CONFIG_MEMBER = "ttc_sumo_config.json"


def resolve_model_path(path: str | Path) -> Path:
    """A model zip from a zip path or a training output directory."""
    p = Path(path)
    if p.is_dir():
        for candidate in (p / "model.zip", *sorted((p / "checkpoints").glob("*.zip"))[-1:]):
            if candidate.exists():
                return candidate
        raise FileNotFoundError(f"no model.zip (or checkpoint) in {p}")
    if not p.exists():
        raise FileNotFoundError(f"model not found: {p}")
    return p


def embed_config(model_zip: str | Path, config: dict[str, Any]) -> None:
    """Store ``config`` (``{"train": ..., "scenario": ...}``) inside a saved model zip, so the
    model file alone says what it was trained with (observation, safety layer, threshold)."""
    with zipfile.ZipFile(model_zip, "a") as z:
        if CONFIG_MEMBER in z.namelist():
            raise ValueError(f"{model_zip} already carries a {CONFIG_MEMBER}")
        z.writestr(CONFIG_MEMBER, json.dumps(config, indent=2) + "\n")


def model_config(path: str | Path) -> dict[str, Any] | None:
    """The training config of a model: the one it carries, else a ``config.json`` beside it
    (models saved before they carried one), else None."""
    p = resolve_model_path(path)
    try:
        with zipfile.ZipFile(p) as z:
            if CONFIG_MEMBER in z.namelist():
                return json.loads(z.read(CONFIG_MEMBER))
    except zipfile.BadZipFile:
        raise ValueError(f"{p} is not a model zip (stable-baselines3 PPO)") from None
    for d in (p.parent, p.parent.parent):
        cfg = d / "config.json"
        if cfg.exists():
            return json.loads(cfg.read_text())
    return None
