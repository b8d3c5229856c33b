"""Shipped controllers: the acting part of a trained policy, small and safe to load.

A training run's ``model.zip`` is SB3's full model: actor, critic and Adam's state (~2 MB),
loaded by unpickling. A *controller* keeps only what acting needs: the actor MLP's weights and
the action head (~0.35 MB), with the training config (observation, safety layer, threshold)
beside them. It is a zip of

* ``actor.pt``: ``torch.save`` of plain tensors, numbers and strings, loaded with
  ``torch.load(weights_only=True)`` (no code runs while loading);
* ``ttc_sumo_config.json``: the run's training config, as models carry it
  (:data:`agents.model_files.CONFIG_MEMBER`).

``ppo:PATH`` accepts a controller wherever it accepts a model (``run``, ``eval``, ``replay``).
Greedy actions are those of the model it came from (tested).

    ttc-sumo export --model runs/hard/ttc_goal_shield/seed_3 --out hard_ttc_goal_shield.zip
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy

from agents.masked_policy import MaskedActorCriticPolicy
from agents.model_files import CONFIG_MEMBER, model_config, resolve_model_path
from ttc_sumo.atomic_files import atomic_path

FORMAT = "ttc-sumo-controller/1"
ACTOR_MEMBER = "actor.pt"
_ACTOR_KEYS = ("mlp_extractor.policy_net.", "action_net.")


def is_controller(path: str | Path) -> bool:
    """Whether ``path`` is a controller zip (not a full SB3 model)."""
    try:
        with zipfile.ZipFile(path) as z:
            return ACTOR_MEMBER in z.namelist()
    except (zipfile.BadZipFile, FileNotFoundError, IsADirectoryError):
        return False


def export_controller(model: str | Path, out: str | Path) -> Path:
    """Write the controller of a trained model (zip or run directory) to ``out``."""
    from stable_baselines3 import PPO

    src = resolve_model_path(model)
    if is_controller(src):
        raise ValueError(
            f"{src} is already a controller; export takes a trained model (model.zip or its run directory)"
        )
    config = model_config(src)
    if config is None:
        raise ValueError(f"{src} carries no training config and has no config.json beside it")
    policy = PPO.load(str(src), device="cpu").policy
    if not isinstance(policy.action_space, spaces.Discrete) or not isinstance(policy.observation_space, spaces.Box):
        raise ValueError(f"{src}: a controller needs a Box observation and a Discrete action space")
    payload: dict[str, Any] = {
        "format": FORMAT,
        "observation_shape": list(policy.observation_space.shape),
        "observation_low": float(np.min(policy.observation_space.low)),
        "observation_high": float(np.max(policy.observation_space.high)),
        "n_actions": int(policy.action_space.n),
        "net_arch": list(policy.net_arch if isinstance(policy.net_arch, list) else policy.net_arch["pi"]),
        "activation": policy.activation_fn.__name__,
        "masked": isinstance(policy, MaskedActorCriticPolicy),
        "state_dict": {k: v.clone() for k, v in policy.state_dict().items() if k.startswith(_ACTOR_KEYS)},
    }
    buf = io.BytesIO()
    th.save(payload, buf)
    out = Path(out)
    with atomic_path(out) as tmp, zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as z:
        z.writestr(ACTOR_MEMBER, buf.getvalue())
        z.writestr(CONFIG_MEMBER, json.dumps(config, indent=2) + "\n")
    return out


def load_controller(path: str | Path) -> ActorCriticPolicy:
    """The acting policy of a controller zip (its critic is left untrained: acting never uses it)."""
    with zipfile.ZipFile(path) as z:
        payload = th.load(io.BytesIO(z.read(ACTOR_MEMBER)), map_location="cpu", weights_only=True)
    if payload.get("format") != FORMAT:
        raise ValueError(f"{path}: not a {FORMAT} controller (format {payload.get('format')!r})")
    activation = getattr(th.nn, payload["activation"], None)
    if activation is None:
        raise ValueError(f"{path}: unknown activation {payload['activation']!r}")
    shape = tuple(payload["observation_shape"])
    obs_space = spaces.Box(payload["observation_low"], payload["observation_high"], shape, np.float32)
    arch = list(payload["net_arch"])
    policy = (MaskedActorCriticPolicy if payload.get("masked", False) else ActorCriticPolicy)(
        obs_space,
        spaces.Discrete(payload["n_actions"]),
        lr_schedule=lambda _: 0.0,
        net_arch={"pi": arch, "vf": arch},
        activation_fn=activation,
    )
    missing, unexpected = policy.load_state_dict(payload["state_dict"], strict=False)
    if unexpected or any(k.startswith(_ACTOR_KEYS) for k in missing):
        raise ValueError(f"{path}: weights do not fit the actor (missing {missing}, unexpected {unexpected})")
    policy.set_training_mode(False)
    return policy
