"""A pool of ramp-merge environments: in this process, or one SUMO per subprocess.

libsumo runs one simulation per process, so ``n_workers >= 1`` starts that many worker
processes (``spawn``), each owning one :class:`~ttc_sumo.envs.ramp_merge.RampMergeEnv`;
``n_workers = 0`` keeps a single env in the calling process (no IPC; the right choice
when several training runs already share the cores).
"""

from __future__ import annotations

import multiprocessing as mp
import traceback
from multiprocessing.connection import Connection
from multiprocessing.process import BaseProcess
from typing import Any

StepResult = tuple[dict, dict, dict, dict, dict]


def _worker(conn: Connection, env_kwargs: dict[str, Any]) -> None:
    import torch

    torch.set_num_threads(1)
    from ttc_sumo.envs.ramp_merge import RampMergeEnv

    env = None
    try:
        env = RampMergeEnv(**env_kwargs)
        conn.send(("ok", None))
        while True:
            cmd, data = conn.recv()
            if cmd == "reset":
                conn.send(("ok", env.reset(seed=data)))
            elif cmd == "step":
                conn.send(("ok", env.step(data)))
            elif cmd == "close":
                conn.send(("ok", None))
                break
    except EOFError:
        pass
    except Exception:  # report to the parent instead of dying silently
        conn.send(("error", traceback.format_exc()))
    finally:
        if env is not None:
            env.close()


def scenario_agents(env_kwargs: dict[str, Any]) -> list[str]:
    """The AV ids of the env that ``env_kwargs`` build (without building it)."""
    from ttc_sumo.road.scenario import Scenario, load_scenario

    sc = env_kwargs.get("scenario", "simple")
    sc = sc if isinstance(sc, Scenario) else load_scenario(sc)
    return [f"av_{i}" for i in range(sc.n_avs)]


class WorkerError(RuntimeError):
    """An environment worker failed; the message carries its traceback."""


class EnvPool:
    """``max(n_workers, 1)`` environments stepped together."""

    def __init__(self, env_kwargs: dict[str, Any], n_workers: int = 1) -> None:
        if n_workers < 0:
            raise ValueError(f"n_workers must be >= 0, got {n_workers}")
        self.env_kwargs = env_kwargs
        self.in_process = n_workers == 0
        self.size = max(n_workers, 1)
        self._local = None
        self._conns: list[Connection] = []
        self._procs: list[BaseProcess] = []  # spawn-context processes
        if self.in_process:
            from ttc_sumo.envs.ramp_merge import RampMergeEnv

            self._local = RampMergeEnv(**env_kwargs)
        else:
            ctx = mp.get_context("spawn")
            for _ in range(self.size):
                parent, child = ctx.Pipe()
                proc = ctx.Process(target=_worker, args=(child, env_kwargs), daemon=True)
                proc.start()
                child.close()
                self._conns.append(parent)
                self._procs.append(proc)
            for i in range(self.size):
                self._recv(i)

    @property
    def possible_agents(self) -> list[str]:
        return scenario_agents(self.env_kwargs)

    def _recv(self, i: int) -> Any:
        try:
            status, data = self._conns[i].recv()
        except EOFError:
            raise WorkerError(f"environment worker {i} died") from None
        if status == "error":
            raise WorkerError(f"environment worker {i} failed:\n{data}")
        return data

    def reset(self, seeds: dict[int, int]) -> dict[int, tuple[dict, dict]]:
        """Reset the workers in ``seeds`` (worker -> seed) together."""
        if self._local is not None:
            return {i: self._local.reset(seed=s) for i, s in seeds.items()}
        for i, s in seeds.items():
            self._conns[i].send(("reset", s))
        return {i: self._recv(i) for i in seeds}

    def step(self, actions: dict[int, dict[str, int]]) -> dict[int, StepResult]:
        """Step the workers in ``actions`` (worker -> agent actions) together."""
        if self._local is not None:
            return {i: self._local.step(a) for i, a in actions.items()}
        for i, a in actions.items():
            self._conns[i].send(("step", a))
        return {i: self._recv(i) for i in actions}

    def close(self) -> None:
        if self._local is not None:
            self._local.close()
            self._local = None
        for conn, proc in zip(self._conns, self._procs, strict=True):
            try:
                conn.send(("close", None))
                conn.recv()
            except (BrokenPipeError, EOFError, OSError):
                pass
            proc.join(timeout=10)
            if proc.is_alive():
                proc.kill()
        self._conns, self._procs = [], []

    def __enter__(self) -> EnvPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
