"""Watch one episode: sumo-gui (or rgb_array frames), PNG/GIF recording, trace replay."""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from agents.evaluate import run_episode
from agents.reference import Policy
from ttc_sumo.env import RampMergeEnv
from ttc_sumo.env_config import EnvConfig
from ttc_sumo.scenario import Scenario
from ttc_sumo.trace import Trace, compare_decision

log = logging.getLogger(__name__)


class TraceMismatch(RuntimeError):
    """A replayed episode differs from its recording."""


@dataclass
class ReplayResult:
    metrics: dict[str, float]
    decisions: int = 0
    frames: list[Path] = field(default_factory=list)
    gif: Path | None = None


def replay_episode(
    scenario: Scenario | str | Path,
    policy: Policy,
    seed: int,
    config: EnvConfig | None = None,
    *,
    gui: bool = False,
    record: str | Path | None = None,
    save_trace: str | Path | None = None,
    sumo_output: str | Path | None = None,
    expected: Trace | None = None,
    gui_delay: float = 50.0,
    **options: Any,
) -> ReplayResult:
    """Run one episode under ``config`` (plus :class:`EnvConfig` keyword ``options``; the
    env's ``av_driver`` is the policy's); ``record`` saves a PNG per decision (sumo-gui
    screenshots with ``gui``, rendered frames without) and ``replay.gif``; ``expected``
    checks each decision against a recorded trace and raises :class:`TraceMismatch` at
    the first difference."""
    env = RampMergeEnv(
        scenario,
        config,
        gui=gui,
        gui_delay=gui_delay,
        render_mode=None if gui or record is None else "rgb_array",
        sumo_output=sumo_output,
        **{**options, "av_driver": policy.av_driver},
    )
    out = Path(record) if record is not None else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    result = ReplayResult(metrics={})

    def on_decision(env: RampMergeEnv, before: dict, actions: dict, rewards: dict, infos: dict) -> None:
        k = result.decisions
        result.decisions += 1
        if expected is not None:
            if k >= len(expected.decisions):
                raise TraceMismatch(f"the episode goes on past the recorded {len(expected.decisions)} decisions")
            diff = compare_decision(expected.decisions[k], before, infos, rewards)
            if diff is not None:
                raise TraceMismatch(diff)
        if out is not None:
            path = out / f"frame_{k:04d}.png"
            if gui:
                env.gui_screenshot(path)  # written after the next simulation step
            else:
                from PIL import Image

                Image.fromarray(env.render()).save(path)
            result.frames.append(path)

    try:
        result.metrics = run_episode(env, policy, seed, trace=save_trace, on_decision=on_decision)
        if out is not None:
            env.flush_gui()  # write the last screenshot
    finally:
        env.close()
    if expected is not None and result.decisions != len(expected.decisions):
        raise TraceMismatch(f"replay ended after {result.decisions} of {len(expected.decisions)} recorded decisions")
    if out is not None:
        result.gif = _gif([p for p in result.frames if p.exists()], out / "replay.gif")
    return result


def _gif(frames: list[Path], path: Path, ms_per_frame: int = 200) -> Path | None:
    """An animated GIF of the frames (Pillow)."""
    if not frames:
        return None
    from PIL import Image

    images = [Image.open(p).convert("P", palette=Image.Palette.ADAPTIVE) for p in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=ms_per_frame, loop=0)
    return path
