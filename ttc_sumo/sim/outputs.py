"""SUMO's own per-episode output files (``sumo_output=DIR``: ``DIR/episode_<k>/``)."""

from __future__ import annotations

from pathlib import Path


def episode_output_args(root: Path | None, episode: int) -> list[str]:
    """SUMO options writing tripinfo, collisions, fcd and ssm (TTC/DRAC/PET) of ``episode`` under
    ``root`` (the directory is created); none without ``root``."""
    if root is None:
        return []
    d = root / f"episode_{episode}"
    d.mkdir(parents=True, exist_ok=True)
    # fmt: off
    return [
        "--tripinfo-output", str(d / "tripinfo.xml"),
        "--collision-output", str(d / "collisions.xml"),
        "--fcd-output", str(d / "fcd.xml"),
        "--device.ssm.probability", "1",
        "--device.ssm.measures", "TTC DRAC PET",
        "--device.ssm.thresholds", "10 3 2",
        "--device.ssm.range", "100",
        "--device.ssm.file", str(d / "ssm.xml"),
    ]
    # fmt: on
