"""Train the shared PPO policy of the AVs: config, checkpoints, resume, evaluation curves.

An output directory holds::

    config.json        the exact TrainConfig (and the scenario it resolved to), and its
                       sessions: one per train call, where it started (0 or the checkpoint
                       resumed from), the commit and the machine
    model.zip          the final model (SB3 format)
    checkpoints/       model_<timesteps>.zip + state_<timesteps>.json, every checkpoint_every updates
    metrics.csv        one row per evaluation: timesteps, arrivals, collisions, missed, mean_speed, ...
    train_episodes.csv one row per finished training episode
    tb/                TensorBoard logs (SB3's rollout/ train/ time/ tags, ours under ttc_sumo/)

"32 parallel environments" (Table 1) maps to AV transitions, not SUMO processes: one
update uses ``n_steps * n_envs`` = 240 * 32 = 7680 real AV transitions, gathered from
``n_workers`` SUMO processes (libsumo: one simulation per process) each running whole
episodes with all of the scenario's AVs sharing the policy. The run's options are a
:class:`~agents.train_config.TrainConfig` (re-exported here with :data:`DEFAULT_TRAIN_ENV`).
"""

from __future__ import annotations

import contextlib
import csv
import json
import logging
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from tqdm.contrib.logging import logging_redirect_tqdm

from agents.model_files import embed_config
from agents.ppo import SharedPPO
from agents.provenance import training_session
from agents.rollout import SharedPolicyCollector
from agents.seeds import OFFSETS, episode_seeds, seed_function
from agents.train_config import DEFAULT_TRAIN_ENV, TrainConfig, saved_train_config
from agents.workers import EnvPool
from ttc_sumo.envs.metrics import EPISODE_METRICS, EVAL_FIELDS

__all__ = [
    "DEFAULT_TRAIN_ENV",
    "EVAL_SEED_OFFSET",
    "TrainConfig",
    "TrainingCallback",
    "evaluate_pool",
    "make_pool",
    "save_checkpoint",
    "train",
]
log = logging.getLogger(__name__)

EVAL_SEED_OFFSET = OFFSETS["eval"]  # the offset scheme's: evaluation episodes never share a seed with training ones


def evaluate_pool(
    model: BaseAlgorithm, pool: EnvPool, episodes: int, seed: int | Callable[[int], int]
) -> list[dict[str, float]]:
    """Greedy-policy episodes on the pool's workers, in parallel; episode k uses ``seed(k)``
    (``seed + k`` for an int ``seed``)."""
    results: list[dict[str, float]] = []
    seeds = map(seed_function(seed), range(episodes))
    running = _start_episodes(pool, list(range(pool.size)), seeds)
    while running:
        actions = {w: _greedy_actions(model, obs) for w, obs in running.items()}
        ended = []
        for w, (nobs, _, term, trunc, infos) in pool.step(actions).items():
            running[w] = {a: nobs[a] for a in nobs if not (term[a] or trunc[a])}
            if not running[w]:
                results.append(next(iter(infos.values()))[EPISODE_METRICS])
                ended.append(w)
        for w in ended:
            del running[w]
        running.update(_start_episodes(pool, ended, seeds))
    return results


def _start_episodes(pool: EnvPool, workers: list[int], seeds: Iterator[int]) -> dict[int, dict[str, np.ndarray]]:
    """Reset ``workers`` with the next ``seeds`` (as many as are left); their first observations."""
    starts = dict(zip(workers, seeds, strict=False))  # zip stops at the last worker: no seed is skipped
    return {w: obs for w, (obs, _) in pool.reset(starts).items()}


def _greedy_actions(model: BaseAlgorithm, obs: dict[str, np.ndarray]) -> dict[str, int]:
    """``model``'s deterministic actions for the AVs of one env, in one batch."""
    agents = sorted(obs)
    acts, _ = model.predict(np.stack([obs[a] for a in agents]), deterministic=True)
    return {a: int(x) for a, x in zip(agents, np.asarray(acts).reshape(-1), strict=True)}


class TrainingCallback(BaseCallback):
    """Progress bar, evaluation curves, training-episode log and checkpoints."""

    def __init__(
        self, cfg: TrainConfig, out: Path, pool: EnvPool, collector: SharedPolicyCollector, progress: bool = True
    ) -> None:
        super().__init__()
        self.progress = progress
        self.cfg, self.out, self.pool, self.collector = cfg, out, pool, collector
        self.pbar = None
        self._updates = 0
        self._last_eval = 0  # timesteps of the last evaluation (set when training starts)
        self._episodes_logged = len(collector.finished)
        self._boundary: tuple[int, int] | None = None  # (timesteps, episodes started) at the last update

    def _on_rollout_start(self) -> None:
        self._boundary = (self.model.num_timesteps, self.collector.episodes_started)

    def checkpoint_at_interrupt(self) -> Path | None:
        """On Ctrl-C: a checkpoint to resume from. Interrupted while collecting, it is the last
        finished update's (its weights and count; the partial rollout is dropped); during an
        update, the weights as they are with the count of the rollout being trained on (the
        rest of that update is skipped). None before the first rollout."""
        if self._boundary is None:
            return None
        if not getattr(self.model, "updating", False):
            self.model.num_timesteps, self.collector.episodes_started = self._boundary
        return save_checkpoint(self.model, self.collector, self.out)

    def close(self) -> None:
        if self.pbar is not None:
            self.pbar.close()

    def _on_training_start(self) -> None:
        from tqdm.auto import tqdm

        if self.progress:
            self.pbar = tqdm(total=self.cfg.timesteps, initial=self.num_timesteps, unit="step", dynamic_ncols=True)
        self._last_eval = self.num_timesteps - (self.num_timesteps % self.cfg.eval_every)
        if self.num_timesteps == 0:
            self._evaluate()

    def _on_step(self) -> bool:
        if self.pbar is not None:
            self.pbar.n = min(self.num_timesteps, self.cfg.timesteps)
            self.pbar.refresh() if self.n_calls % 50 == 0 else None
        return True

    def _on_training_end(self) -> None:
        if self.num_timesteps > self._last_eval:  # the curve always ends at the final model
            self._last_eval = self.num_timesteps
            self._evaluate()
        if self.pbar is not None:
            self.pbar.n = self.num_timesteps
            self.pbar.close()

    def _on_rollout_end(self) -> None:
        self._updates += 1
        self._log_training_episodes()
        if self.num_timesteps - self._last_eval >= self.cfg.eval_every:
            self._last_eval = self.num_timesteps
            self._evaluate()
        if self._updates % self.cfg.checkpoint_every == 0:
            save_checkpoint(self.model, self.collector, self.out)

    def _log_training_episodes(self) -> None:
        new = self.collector.finished[self._episodes_logged :]
        self._episodes_logged = len(self.collector.finished)
        if not new:
            return
        path = self.out / "train_episodes.csv"
        write_header = not path.exists()
        with path.open("a", newline="") as f:
            w = csv.writer(f)
            if write_header:
                w.writerow(["timesteps", *EVAL_FIELDS])
            for m in new:
                w.writerow([self.num_timesteps, *(m[k] for k in EVAL_FIELDS)])
        for k in ("arrivals", "collisions", "mean_speed", "interventions"):
            self.logger.record(f"ttc_sumo/train_{k}", float(np.mean([m[k] for m in new])))

    def _evaluate(self) -> None:
        t = time.perf_counter()
        seeds = episode_seeds(self.cfg.seed, "eval", self.cfg.seed_scheme)
        res = evaluate_pool(self.model, self.pool, self.cfg.eval_episodes, seeds)
        self.collector.invalidate()  # the pool's running training episodes were replaced
        mean = {k: float(np.mean([r[k] for r in res])) for k in EVAL_FIELDS}
        std = {k: float(np.std([r[k] for r in res])) for k in EVAL_FIELDS}
        for k in EVAL_FIELDS:
            self.logger.record(f"ttc_sumo/eval_{k}", mean[k])
        self._write_metrics(len(res), mean, std)
        log.log(
            logging.INFO if self.progress else logging.DEBUG,
            "eval @%d: arrivals %.2f collisions %.2f speed %.1f (%.1fs)",
            self.num_timesteps,
            mean["arrivals"],
            mean["collisions"],
            mean["mean_speed"],
            time.perf_counter() - t,
        )
        if self.logger is not None:
            self.logger.dump(self.num_timesteps)

    def _write_metrics(self, episodes: int, mean: dict[str, float], std: dict[str, float]) -> None:
        """One row of ``metrics.csv`` (its header first if the file is new)."""
        path = self.out / "metrics.csv"
        write_header = not path.exists()
        with path.open("a", newline="") as f:
            w = csv.writer(f)
            if write_header:
                w.writerow(["timesteps", "episodes", *EVAL_FIELDS, *(f"{k}_std" for k in EVAL_FIELDS)])
            w.writerow([self.num_timesteps, episodes, *(mean[k] for k in EVAL_FIELDS), *(std[k] for k in EVAL_FIELDS)])


def save_checkpoint(model: BaseAlgorithm, collector: SharedPolicyCollector, out: Path) -> Path:
    ck = out / "checkpoints"
    ck.mkdir(parents=True, exist_ok=True)
    path = ck / f"model_{model.num_timesteps:09d}.zip"
    model.save(str(path))
    embed_config(path, json.loads((out / "config.json").read_text()))
    state = {"num_timesteps": model.num_timesteps, "episodes_started": collector.episodes_started}
    (ck / f"state_{model.num_timesteps:09d}.json").write_text(json.dumps(state))
    return path


def _latest_checkpoint(out: Path) -> tuple[Path, dict] | None:
    states = sorted((out / "checkpoints").glob("state_*.json"))
    for st in reversed(states):
        model = st.with_name(st.name.replace("state_", "model_").replace(".json", ".zip"))
        if model.exists():
            return model, json.loads(st.read_text())
    return None


def _truncate_csv(path: Path, max_timesteps: int) -> None:
    """Drop rows logged after the checkpoint we resume from (they will be redone)."""
    if not path.exists():
        return
    rows = list(csv.reader(path.open()))
    kept = [rows[0]] + [r for r in rows[1:] if int(float(r[0])) <= max_timesteps]
    with path.open("w", newline="") as f:
        csv.writer(f).writerows(kept)


def _differing_fields(saved: TrainConfig, new: TrainConfig, ignore: tuple[str, ...] = ()) -> list[str]:
    """``field: saved -> new`` for every option (nested ones dotted, e.g. ``env.safety``) that differs."""

    def flat(d: dict, prefix: str = "") -> dict:
        out: dict = {}
        for k, v in d.items():
            out.update(flat(v, f"{prefix}{k}.") if isinstance(v, dict) else {f"{prefix}{k}": v})
        return out

    a, b = flat(saved.model_dump()), flat(new.model_dump())
    keys = sorted(k for k in a.keys() | b.keys() if k not in ignore and a.get(k) != b.get(k))
    return [f"{k}: {a.get(k)!r} -> {b.get(k)!r}" for k in keys]


def _check_out_dir(cfg: TrainConfig, out: Path, resume: bool) -> TrainConfig:
    """A new run needs a fresh ``out``; a resumed one the same options as the saved config, and
    keeps its seed scheme (a run made before the schemes goes on with ``offset``): the config to run."""
    cfg_path = out / "config.json"
    if not resume:
        if (out / "model.zip").exists() or _latest_checkpoint(out):
            raise FileExistsError(f"{out} already holds a run; pass --resume to continue it or choose another --out")
        return cfg
    if not cfg_path.exists():
        raise FileNotFoundError(f"--resume: {out} has no config.json; start a new run instead")
    saved = saved_train_config(json.loads(cfg_path.read_text())["train"])
    differing = _differing_fields(saved, cfg, ignore=("timesteps", "n_workers", "worker_backend", "seed_scheme"))
    if differing:
        raise ValueError(
            f"--resume: the options differ from {cfg_path} ({'; '.join(differing)}); resume with the same options"
        )
    if saved.seed_scheme != cfg.seed_scheme:
        log.info("--resume: %s keeps its seed scheme %r", out, saved.seed_scheme)
    return cfg.model_copy(update={"seed_scheme": saved.seed_scheme})


def _announce_rounding(cfg: TrainConfig) -> None:
    """Training runs whole updates: say so when ``timesteps`` is not a multiple of one."""
    per_update = cfg.n_steps * cfg.n_envs
    if cfg.timesteps % per_update:
        updates = -(-cfg.timesteps // per_update)
        log.info(
            "--timesteps %d is not a whole number of updates (%d AV transitions each): training %d updates, "
            "%d timesteps",
            cfg.timesteps,
            per_update,
            updates,
            updates * per_update,
        )


def _learn(
    model: SharedPPO, cfg: TrainConfig, callback: TrainingCallback, reset_num_timesteps: bool, out: Path, progress: bool
) -> None:
    """SB3's ``learn`` up to ``cfg.timesteps``; on Ctrl-C, a checkpoint, then the interrupt goes on."""
    # log lines go above the progress bar instead of into it
    with logging_redirect_tqdm() if progress else contextlib.nullcontext():
        try:
            model.learn(
                # SB3 counts total_timesteps on top of the current count when not resetting
                total_timesteps=cfg.timesteps - (0 if reset_num_timesteps else model.num_timesteps),
                callback=callback,
                reset_num_timesteps=reset_num_timesteps,
                tb_log_name="ppo",
            )
        except KeyboardInterrupt:
            callback.close()
            saved = callback.checkpoint_at_interrupt()
            last = saved or (_latest_checkpoint(out) or (None,))[0]
            log.warning("interrupted; %s", f"checkpoint {last}" if last else "no checkpoint yet")
            raise
        finally:
            callback.close()


def make_pool(cfg: TrainConfig):
    """The run's SUMO environments: :class:`EnvPool` (in this process or worker processes) or,
    with ``worker_backend="ray"``, :class:`agents.ray_workers.RayEnvPool` (same interface)."""
    if cfg.worker_backend == "ray":
        from agents.ray_workers import RayEnvPool

        return RayEnvPool(cfg.env_kwargs(), n_workers=cfg.n_workers)
    return EnvPool(cfg.env_kwargs(), n_workers=cfg.n_workers)


def train(cfg: TrainConfig, out: Path, resume: bool = False, progress: bool = True) -> Path:
    """Train (or resume) into ``out``; returns the final model path. ``progress``: a progress
    bar and a log line per evaluation (off: evaluations log at DEBUG, e.g. in experiments)."""
    th.set_num_threads(1)
    out.mkdir(parents=True, exist_ok=True)
    cfg_path = out / "config.json"
    cfg = _check_out_dir(cfg, out, resume)
    scenario = cfg.training_scenario()
    latest = _latest_checkpoint(out) if resume else None
    sessions = json.loads(cfg_path.read_text()).get("sessions", []) if resume else []
    session = training_session(latest[1]["num_timesteps"] if latest else 0)
    saved = {"train": cfg.model_dump(), "scenario": scenario.model_dump(mode="json"), "sessions": [*sessions, session]}
    cfg_path.write_text(json.dumps(saved, indent=2) + "\n")
    pool = make_pool(cfg)
    try:
        collector = SharedPolicyCollector(
            pool, episode_seeds(cfg.seed, "train", cfg.seed_scheme), cfg.gamma, cfg.learn_from
        )
        model = cfg.build_model(tensorboard_log=str(out / "tb"), collector=collector)
        reset_num_timesteps = True
        if resume and latest is None:
            log.warning("--resume: %s has no checkpoint yet; training starts from step 0", out)
        if latest is not None:
            path, state = latest
            log.info("resuming from %s (%d timesteps)", path, state["num_timesteps"])
            model = SharedPPO.load(
                str(path), env=model.get_env(), device="cpu", tensorboard_log=str(out / "tb"), collector=collector
            )
            model.num_timesteps = state["num_timesteps"]
            collector.episodes_started = state["episodes_started"]
            reset_num_timesteps = False
            for name in ("metrics.csv", "train_episodes.csv"):
                _truncate_csv(out / name, state["num_timesteps"])
        callback = TrainingCallback(cfg, out, pool, collector, progress=progress)
        _announce_rounding(cfg)
        if model.num_timesteps < cfg.timesteps:
            _learn(model, cfg, callback, reset_num_timesteps, out, progress)
        final = out / "model.zip"
        model.save(str(final))
        embed_config(final, json.loads(cfg_path.read_text()))
        save_checkpoint(model, collector, out)
        return final
    finally:
        pool.close()
