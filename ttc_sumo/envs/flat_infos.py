"""One number (or array) per info key and the same keys at every reset and step, for clients that
build a spec from the first infos and fill it at every step (TorchRL's ``PettingZooWrapper``).

The env's infos (:mod:`ttc_sumo.envs.infos`) nest two records (``scs``, ``reward_terms``) and add
``episode_metrics`` on the last step only. :class:`FlatInfos` gives, per AV, every flat key as it
is, ``scs_<field>``, ``reward_<term>`` and ``episode_<metric>`` (zeros until the episode's last
step; ``episode_done`` 1 on it). The action mask comes as ``admissible``, not ``action_mask``:
TorchRL 0.11 turns an ``action_mask`` info into its action spec's mask, and that path reads every
agent's observation at every step while it takes an agent with an observation as alive, so it
fails as soon as an AV leaves (``torchrl/envs/libs/pettingzoo.py``, ``_update_action_mask``)::

    from ttc_sumo.envs.flat_infos import FlatInfos
    from ttc_sumo.envs.ramp_merge import RampMergeEnv

    env = FlatInfos(RampMergeEnv("simple", obs="ttc_goal", safety="shield"))
"""

from __future__ import annotations

from typing import Any

from pettingzoo.utils.wrappers import BaseParallelWrapper

from ttc_sumo.envs.infos import NOT_REPLACED, REWARD_TERMS
from ttc_sumo.envs.metrics import EPISODE_METRICS, EpisodeMetrics

#: The ``episode_<metric>`` keys: every metric of :class:`~ttc_sumo.envs.metrics.EpisodeMetrics`.
EPISODE_KEYS: tuple[str, ...] = tuple(EpisodeMetrics().as_dict())


def flat_info(info: dict[str, Any]) -> dict[str, Any]:
    """One AV's info with the records spread into flat keys (see the module docstring)."""
    out = {("admissible" if k == "action_mask" else k): v for k, v in info.items() if not isinstance(v, dict)}
    out.update({f"scs_{k}": v for k, v in info.get("scs", NOT_REPLACED).items()})
    terms = info.get("reward_terms", {})
    out.update({f"reward_{k}": float(terms.get(k, 0.0)) for k in REWARD_TERMS})
    metrics = info.get(EPISODE_METRICS)
    out.update({f"episode_{k}": float(metrics[k]) if metrics else 0.0 for k in EPISODE_KEYS})
    out["episode_done"] = int(metrics is not None)
    return out


class FlatInfos(BaseParallelWrapper):
    """The env with flat, fixed-key infos (see the module docstring); everything else as it is."""

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        obs, infos = self.env.reset(seed=seed, options=options)
        return obs, {a: flat_info(i) for a, i in infos.items()}

    def step(self, actions: dict) -> tuple[dict, dict, dict, dict, dict]:
        obs, rewards, terms, truncs, infos = self.env.step(actions)
        return obs, rewards, terms, truncs, {a: flat_info(i) for a, i in infos.items()}
