"""Parameter-sharing rollouts: every AV's real transitions, and nothing else, train one PPO.

SB3's PPO expects ``n_envs`` slots that all step together; our AVs leave mid-episode, so
fixed slots would need made-up transitions for AVs that are gone. Instead each AV's
trajectory piece is a *segment* and the rollout buffer (:class:`SegmentRolloutBuffer`) is
one long sequence (``n_envs = 1``, ``buffer_size = n_steps * n_envs`` of the config) of
whole segments:

* a segment starts with ``episode_start = 1``, so GAE never links two segments;
* an AV that arrives, crashes or misses ends its segment as terminal;
* a segment cut by the time limit, by the end of the rollout or by the buffer filling up
  is bootstrapped the SB3 way: ``reward += gamma * V(next observation)``.

So every stored transition is one an AV really made, and advantages are exactly those of
per-AV GAE. Which action is stored with SCS on is ``learn_from`` (docs/training.md): the
``executed`` one (default: the reward and the next state are its consequences; its
log-probability under the behaviour policy is recomputed) or the ``proposed`` one. The
safety-only BRAKE (``scs_brake``), outside the policy's action space, is stored as SLOWER,
the policy action closest to it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal, NamedTuple

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.utils import obs_as_tensor

from agents.seeds import seed_function
from agents.workers import EnvPool, StepResult
from ttc_sumo.envs.metrics import EPISODE_METRICS
from ttc_sumo.state.actions import BRAKE, Action

LearnFrom = Literal["executed", "proposed"]
AgentKey = tuple[int, str]  # (worker, agent id)


@dataclass
class Transition:
    obs: np.ndarray
    action: int
    reward: float
    value: float
    log_prob: float


@dataclass
class Segment:
    """Consecutive transitions of one AV; ``steps`` are in order."""

    steps: list[Transition] = field(default_factory=list)


class SegmentRolloutBuffer(RolloutBuffer):
    """SB3's rollout buffer filled with whole :class:`Segment` s as one sequence (``n_envs == 1``).

    :meth:`add_segments` is the only writer of ``pos`` and ``full`` besides SB3's own
    ``reset``; GAE (``compute_returns_and_advantage``) is SB3's, unchanged.
    """

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        device: th.device | str = "auto",
        gae_lambda: float = 1,
        gamma: float = 0.99,
        n_envs: int = 1,
    ) -> None:
        if n_envs != 1:
            raise ValueError(f"SegmentRolloutBuffer stores one sequence of segments: use n_envs=1, got {n_envs}")
        super().__init__(buffer_size, observation_space, action_space, device, gae_lambda, gamma, n_envs)

    def add_segments(self, segments: Sequence[Segment], gamma: float) -> int:
        """Append whole segments, in order, up to the buffer's size; returns the transitions written.

        A segment that does not fit is cut and bootstrapped with ``gamma`` times the value of
        its first dropped transition; later segments are dropped.
        """
        steps: list[Transition] = []
        rewards: list[float] = []
        starts: list[float] = []
        capacity = self.buffer_size - self.pos
        for seg in segments:
            room = capacity - len(steps)
            if room <= 0:
                break
            if not seg.steps:
                continue
            part = seg.steps[:room]
            boot = gamma * seg.steps[room].value if len(seg.steps) > room else 0.0
            steps += part
            rewards += [t.reward for t in part]
            rewards[-1] += boot
            starts += [1.0] + [0.0] * (len(part) - 1)
        if steps:
            self._write(steps, rewards, starts)
        return len(steps)

    def _write(self, steps: list[Transition], rewards: list[float], starts: list[float]) -> None:
        """One vectorised write at ``pos`` instead of ``len(steps)`` calls of ``add``."""
        n = len(steps)
        lo, hi = self.pos, self.pos + n
        self.observations[lo:hi, 0] = np.stack([t.obs for t in steps]).reshape((n, *self.obs_shape))
        self.actions[lo:hi, 0] = np.array([t.action for t in steps]).reshape(n, -1)
        self.rewards[lo:hi, 0] = rewards
        self.episode_starts[lo:hi, 0] = starts
        self.values[lo:hi, 0] = [t.value for t in steps]
        self.log_probs[lo:hi, 0] = [t.log_prob for t in steps]
        self.pos = hi
        self.full = hi == self.buffer_size


def _act(policy: ActorCriticPolicy, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sampled actions, values and the log-probabilities of *every* action, in one forward
    pass of an SB3 ``ActorCriticPolicy`` with a categorical action head (the executed action's
    log-probability then needs no second pass)."""
    with th.no_grad():
        obs_t = obs_as_tensor(obs, policy.device)
        latent_pi, latent_vf = policy.mlp_extractor(policy.extract_features(obs_t))
        log_p = th.log_softmax(policy.action_net(latent_pi), dim=-1)
        actions = th.multinomial(log_p.exp(), 1).reshape(-1)
        values = policy.value_net(latent_vf).reshape(-1)
    return actions.numpy(), values.numpy(), log_p.numpy()


def _values(policy: ActorCriticPolicy, obs: np.ndarray) -> np.ndarray:
    """The critic's values of a batch of observations."""
    with th.no_grad():
        return policy.predict_values(obs_as_tensor(obs, policy.device)).cpu().numpy().reshape(-1)


@dataclass
class _Segments:
    """The segments of one collection: ``done`` in the order they ended, ``open`` still running."""

    open: dict[AgentKey, Segment] = field(default_factory=dict)
    done: list[Segment] = field(default_factory=list)

    def append(self, key: AgentKey, transition: Transition) -> None:
        self.open.setdefault(key, Segment()).steps.append(transition)

    def close(self, key: AgentKey, bootstrap: float | None = None) -> None:
        """End ``key``'s segment; ``bootstrap`` (``gamma * V``) is added to its last reward."""
        seg = self.open.pop(key)
        if bootstrap is not None:
            seg.steps[-1].reward += bootstrap
        self.done.append(seg)


@dataclass
class _Return:
    """The running return and length of one AV's episode."""

    total: float = 0.0
    length: int = 0


class Collected(NamedTuple):
    """What one :meth:`SharedPolicyCollector.collect` did."""

    transitions: int  # real AV transitions collected (the buffer keeps at most its size)
    keep_going: bool  # False if ``on_step`` asked to stop


class SharedPolicyCollector:
    """Runs the AVs of an :class:`EnvPool` with one shared policy and fills rollouts.

    Episode ``k`` (counted over the pool, in start order) is reset with ``seed(k)``
    (:func:`agents.seeds.episode_seeds`), or ``seed + k`` for an int ``seed``.
    """

    def __init__(
        self, pool: EnvPool, seed: int | Callable[[int], int], gamma: float, learn_from: LearnFrom = "executed"
    ) -> None:
        if learn_from not in ("executed", "proposed"):
            raise ValueError(f"learn_from must be 'executed' or 'proposed', got {learn_from!r}")
        self.pool = pool
        self.episode_seed = seed_function(seed)
        self.gamma = gamma
        self.learn_from = learn_from
        self.episodes_started = 0
        self.finished: list[dict[str, float]] = []  # metrics of finished training episodes
        self.agent_returns: list[tuple[float, int]] = []  # (return, length) of finished AVs
        self._obs: dict[int, dict[str, np.ndarray]] = {}
        self._ret: dict[AgentKey, _Return] = {}

    def invalidate(self) -> None:
        """Forget the running episodes (after the pool was used for something else)."""
        self._obs = {}
        self._ret = {}

    def _reset(self, workers: list[int]) -> None:
        seeds = {}
        for w in workers:
            seeds[w] = self.episode_seed(self.episodes_started)
            self.episodes_started += 1
        for w, (obs, _) in self.pool.reset(seeds).items():
            self._obs[w] = obs
            for a in obs:
                self._ret[(w, a)] = _Return()

    def collect(
        self,
        policy: ActorCriticPolicy,
        buffer: SegmentRolloutBuffer,
        n: int,
        on_step: Callable[[int], bool],
    ) -> Collected:
        """Collect at least ``n`` real AV transitions and add them to ``buffer`` as segments.

        ``on_step(collected)`` is called after every step of the pool with the number of
        transitions collected so far in this call (SharedPPO keeps ``num_timesteps`` current
        with it and runs its callbacks); returning False stops the collection early. The
        segments still open at the end are cut and bootstrapped.
        """
        if not self._obs:
            self._reset(list(range(self.pool.size)))
        segments = _Segments()
        count = 0
        keep_going = True
        while keep_going and count < n:
            count += self._step(policy, segments)
            keep_going = on_step(count)
        self._cut_open(policy, segments)
        buffer.add_segments(segments.done, self.gamma)
        return Collected(count, keep_going)

    def _step(self, policy: ActorCriticPolicy, segments: _Segments) -> int:
        """Act for every running AV, step the pool, record the transitions; returns their number."""
        keys = [(w, a) for w in sorted(self._obs) for a in sorted(self._obs[w])]
        obs = np.stack([self._obs[w][a] for w, a in keys])
        actions, values, log_probs_all = _act(policy, obs)
        results = self._step_pool(keys, actions)
        stored = self._stored_actions(keys, actions, results)
        log_probs = log_probs_all[np.arange(len(stored)), stored]
        boot = self._truncation_values(policy, keys, results)
        for i, (w, a) in enumerate(keys):
            reward = float(results[w][1][a])
            transition = Transition(obs[i], int(stored[i]), reward, float(values[i]), float(log_probs[i]))
            self._record((w, a), transition, results[w], boot, segments)
        self._restart_finished_workers(results)
        return len(keys)

    def _step_pool(self, keys: list[AgentKey], actions: np.ndarray) -> dict[int, StepResult]:
        per_worker: dict[int, dict[str, int]] = {}
        for (w, a), act in zip(keys, actions, strict=True):
            per_worker.setdefault(w, {})[a] = int(act)
        return self.pool.step(per_worker)

    def _stored_actions(self, keys: list[AgentKey], actions: np.ndarray, results: dict[int, StepResult]) -> np.ndarray:
        """The actions to train on: the proposed ones, or the executed ones (BRAKE as SLOWER)."""
        if self.learn_from == "proposed":
            return actions
        executed = np.array([results[w][4][a]["executed_action"] for w, a in keys])
        executed[executed == BRAKE] = Action.SLOWER
        return executed

    def _truncation_values(
        self, policy: ActorCriticPolicy, keys: list[AgentKey], results: dict[int, StepResult]
    ) -> dict[AgentKey, float]:
        """Values of the final observations of the AVs truncated by the time limit."""
        truncated = [(w, a) for w, a in keys if results[w][3][a]]
        if not truncated:
            return {}
        final = np.stack([results[w][0][a] for w, a in truncated])
        return {key: float(v) for key, v in zip(truncated, _values(policy, final), strict=True)}

    def _record(
        self,
        key: AgentKey,
        transition: Transition,
        result: StepResult,
        boot: dict[AgentKey, float],
        segments: _Segments,
    ) -> None:
        """Store one AV's transition; end its segment if the AV left (bootstrapped if truncated)."""
        _, _, term, trunc, _ = result
        a = key[1]
        segments.append(key, transition)
        acc = self._ret[key]
        acc.total += transition.reward
        acc.length += 1
        if term[a] or trunc[a]:
            segments.close(key, self.gamma * boot[key] if trunc[a] and not term[a] else None)
            self.agent_returns.append((acc.total, acc.length))
            del self._ret[key]

    def _restart_finished_workers(self, results: dict[int, StepResult]) -> None:
        """Keep the still-driving AVs' observations; reset the workers whose episode ended."""
        finished = []
        for w, (nobs, _, term, trunc, infos) in results.items():
            self._obs[w] = {a: nobs[a] for a in nobs if not (term[a] or trunc[a])}
            if not self._obs[w]:
                self.finished.append(next(iter(infos.values()))[EPISODE_METRICS])
                finished.append(w)
        if finished:
            self._reset(finished)

    def _cut_open(self, policy: ActorCriticPolicy, segments: _Segments) -> None:
        """Cut the segments of the AVs still driving, bootstrapped from their current observation."""
        if not segments.open:
            return
        cut = list(segments.open)
        values = _values(policy, np.stack([self._obs[w][a] for w, a in cut]))
        for key, v in zip(cut, values, strict=True):
            segments.close(key, self.gamma * float(v))
