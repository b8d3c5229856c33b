"""Watch one episode: sumo-gui (or rgb_array frames), PNG/GIF recording, trace replay."""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from agents.evaluate import run_episode
from agents.reference import Policy
from ttc_sumo.envs.config import EnvConfig
from ttc_sumo.envs.ramp_merge import RampMergeEnv
from ttc_sumo.envs.trace import Trace, compare_decision
from ttc_sumo.road.scenario import Scenario

log = logging.getLogger(__name__)


class TraceMismatch(RuntimeError):
    """A replayed episode differs from its recording."""


@dataclass
class ReplayResult:
    metrics: dict[str, float]
    decisions: int = 0
    frames: list[Path] = field(default_factory=list)
    gif: Path | None = None
    violations: list[dict[str, float | str]] = field(default_factory=list)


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
    watcher = _Watcher(Path(record) if record is not None else None, gui, expected)
    try:
        watcher.result.metrics = run_episode(env, policy, seed, trace=save_trace, on_decision=watcher.on_decision)
        watcher.result.violations = [v.as_dict() for v in env.violations]
        if record is not None:
            env.flush_gui()  # write the last screenshot
    finally:
        env.close()
    return watcher.finish()


class _Watcher:
    """Checks each decision against a recording and saves a frame of it."""

    def __init__(self, out: Path | None, gui: bool, expected: Trace | None) -> None:
        self.out, self.gui, self.expected = out, gui, expected
        self.result = ReplayResult(metrics={})
        if out is not None:
            out.mkdir(parents=True, exist_ok=True)

    def on_decision(self, env: RampMergeEnv, before: dict, actions: dict, rewards: dict, infos: dict) -> None:
        k = self.result.decisions
        self.result.decisions += 1
        if self.expected is not None:
            self._check(k, before, infos, rewards)
        if self.out is not None:
            self._save_frame(env, self.out / f"frame_{k:04d}.png")

    def _check(self, k: int, before: dict, infos: dict, rewards: dict) -> None:
        recorded = self.expected.decisions if self.expected is not None else []
        if k >= len(recorded):
            raise TraceMismatch(f"the episode goes on past the recorded {len(recorded)} decisions")
        diff = compare_decision(recorded[k], before, infos, rewards)
        if diff is not None:
            raise TraceMismatch(diff)

    def _save_frame(self, env: RampMergeEnv, path: Path) -> None:
        if self.gui:
            env.gui_screenshot(path)  # written after the next simulation step
        else:
            from PIL import Image

            frame = env.render()
            if frame is None:
                raise RuntimeError("recording without --gui needs the env's render_mode='rgb_array'")
            Image.fromarray(frame).save(path)
        self.result.frames.append(path)

    def finish(self) -> ReplayResult:
        """The result once the episode is over (raises if a recording had more decisions)."""
        res = self.result
        if self.expected is not None and res.decisions != len(self.expected.decisions):
            raise TraceMismatch(
                f"replay ended after {res.decisions} of {len(self.expected.decisions)} recorded decisions"
            )
        if self.out is not None:
            res.gif = _gif([p for p in res.frames if p.exists()], self.out / "replay.gif")
        return res


def _gif(frames: list[Path], path: Path, ms_per_frame: int = 200) -> Path | None:
    """An animated GIF of the frames (Pillow)."""
    if not frames:
        return None
    from PIL import Image

    images = [Image.open(p).convert("P", palette=Image.Palette.ADAPTIVE) for p in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=ms_per_frame, loop=0)
    return path
