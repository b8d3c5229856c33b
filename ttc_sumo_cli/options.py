"""The env options of ``run``, ``eval``, ``train`` and ``replay``: the flags of
:class:`~ttc_sumo.envs.config.EnvConfig`'s fields (``--obs``, ``--safety``, ``--ttc-threshold``,
``--target-speeds``, ``--reset``) and the config they give on top of a base (a ``ppo:`` model's own, the training
defaults, or EnvConfig's). The cross-flag checks read the safety layers' registry."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from ttc_sumo.envs.config import EnvConfig
from ttc_sumo.observations import OBSERVATIONS
from ttc_sumo.safety import SAFETY_LAYERS
from ttc_sumo_cli.flags import FieldFlags

if TYPE_CHECKING:
    from agents.reference import Policy
    from agents.train_config import TrainConfig

#: The env options unless given (a run or an evaluation reloads SUMO per episode unless told).
ENV_DEFAULTS = EnvConfig()


def add_env_flags(
    flags: FieldFlags, *, base: EnvConfig | None = None, model_default: str = "", reset: bool = True
) -> None:
    """``--obs``, ``--safety``, ``--ttc-threshold``, ``--target-speeds`` (and ``--reset``). With ``base`` (train),
    the defaults are its values; without (run, eval, replay), the options are not given unless
    given and the command decides (a ``ppo:`` model's own, else :data:`ENV_DEFAULTS`), which
    ``model_default`` says in the help (``{}``: the fallback's value)."""
    for name, registry in (("obs", OBSERVATIONS), ("safety", SAFETY_LAYERS)):
        if base is not None:
            flags.add(EnvConfig, name, base=base, choices_from=registry)
        else:
            text = model_default.format(getattr(ENV_DEFAULTS, name))
            flags.add(EnvConfig, name, default=None, default_text=text, choices_from=registry)
    threshold = f"{(base or ENV_DEFAULTS).ttc_threshold}"
    text = threshold if base is not None else f"{threshold}; for a ppo model: the model's"
    flags.add(EnvConfig, "ttc_threshold", default=None, default_text=text)
    speeds = "the scenario's" if base is None or base.target_speeds is None else str(list(base.target_speeds))
    flags.add(
        EnvConfig,
        "target_speeds",
        default=None,
        metavar="M/S",
        default_text=speeds if base is not None else f"{speeds}; for a ppo model: the model's",
    )
    if reset:
        flags.add(EnvConfig, "reset")


def model_train_config(policy: str) -> TrainConfig | None:
    """The training config saved with a ``ppo:PATH`` model, if any."""
    if not policy.startswith("ppo:"):
        return None
    from agents.model_files import model_config
    from agents.train_config import saved_train_config

    saved = model_config(policy[4:])
    return saved_train_config(saved["train"]) if saved else None


def env_options(args: argparse.Namespace, base: EnvConfig = ENV_DEFAULTS) -> EnvConfig:
    """The env options of the flags given on top of ``base`` (a model's: its observation, safety
    layer, threshold...); ``reset`` is the flag's or :data:`ENV_DEFAULTS`'s, never the base's."""
    given = args.flags.values(args, EnvConfig)
    config = EnvConfig.with_options(base, **{"reset": ENV_DEFAULTS.reset, **given})
    check_threshold_used(args, config)
    if given.get("target_speeds") is not None and isinstance(getattr(args, "scenario", None), str):
        from ttc_sumo.road.scenario import load_scenario

        scenario = load_scenario(args.scenario)
        try:
            config.scenario_for(scenario)
        except ValueError as exc:
            raise ValueError(
                f"--target-speeds {' '.join(f'{v:g}' for v in given['target_speeds'])}: {str(exc).split(': ', 1)[-1]}"
            ) from None
    return config


def policy_env_options(args: argparse.Namespace, policy: str) -> EnvConfig:
    """The env options for ``--policy``: a ``ppo:`` model's own (else :data:`ENV_DEFAULTS`)
    under the flags given (``run`` and ``replay``)."""
    cfg = model_train_config(policy)
    return env_options(args, cfg.env if cfg is not None else ENV_DEFAULTS)


def check_threshold_used(args: argparse.Namespace, config: EnvConfig) -> None:
    """Refuse ``--ttc-threshold`` with a safety layer that does not read it."""
    if args.ttc_threshold is not None and not config.layer.uses_threshold:
        readers = "|".join(name for name, layer in SAFETY_LAYERS.items() if layer.uses_threshold)
        raise ValueError(
            f"--ttc-threshold does nothing with --safety {config.safety}: drop it or use --safety {readers}"
        )


def check_policy_drives(config: EnvConfig, policy: Policy) -> None:
    """Refuse a safety layer with a policy that lets SUMO drive (it has no actions to check)."""
    if config.safety != "none" and policy.av_driver == "sumo":
        raise ValueError(
            f"--safety {config.safety} wraps a policy's actions; the 'sumo' policy lets SUMO drive (use --safety none)"
        )
