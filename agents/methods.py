"""The experiment methods of the ablation: one :class:`Method` per name in the :data:`METHODS`
registry, with the env options of its runs, its label in tables and plots, and whether it is
one of the paper's three (section 4.1).

Tables, plots, the CLI's ``--methods`` and run discovery all read the methods from
:data:`METHODS`, in registration order. A new method is one registration, in your own module::

    METHODS.register("ttc_goal_brake", Method("ttc_goal_brake", EnvConfig(obs="ttc_goal", safety="scs-brake"),
                                              "PPO, TTC-goal + SCS-brake"))

This module imports neither torch nor SB3: the CLI builds its help from it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from ttc_sumo.envs.config import EnvConfig
from ttc_sumo.registry import Registry


@dataclass(frozen=True)
class Method:
    """One method of the ablation.

    Attributes:
        name: its name (run directories, ``--methods``, the tables' ``group`` column).
        env: the env options of its training runs and evaluations.
        label: its name in the plots' legends.
        paper: one of the paper's methods (what ``experiment ablation`` trains unless told otherwise).
        reward: reward weights its training episodes use instead of the task scenario's (the
            others stay the scenario's), e.g. ``{"missed": -10.0}``.
        budget: its training budget as a multiple of the run's (the task's, or ``--timesteps``).
    """

    name: str
    env: EnvConfig
    label: str
    paper: bool = False
    reward: Mapping[str, float | tuple[float, float]] = field(default_factory=dict)
    budget: int = 1

    def __post_init__(self) -> None:
        if self.budget < 1:
            raise ValueError(f"method {self.name!r}: budget must be a whole multiple >= 1, got {self.budget!r}")


#: Target speeds (m/s) of the ``*_slow`` methods: the scenario's 20/25/30 and two below. Under the
#: shield an AV in the left lane next to a platoon at ~20 m/s cannot reach the exit lane at 20 m/s,
#: the lowest default target (measured: docs/safety.md, "The exit").
SLOW_SPEEDS = (10.0, 15.0, 20.0, 25.0, 30.0)
#: ... up to the main road's speed limit (``RampGeometry.main_speed``), which SUMO's driver uses.
LIMIT_SPEEDS = (*SLOW_SPEEDS, 33.33)

#: Every method of the ablation tables, named for its observation and safety layer.
METHODS: Registry[Method] = Registry("experiment method")
for _method in (
    # the paper's three methods (section 4.1)
    Method("kinematic", EnvConfig(obs="kinematic"), "PPO, kinematic", paper=True),
    Method("ttc", EnvConfig(obs="ttc"), "PPO, TTC", paper=True),
    Method("ttc_scs", EnvConfig(obs="ttc", safety="scs"), "PPO, TTC + SCS (proposed)", paper=True),
    # ours: the fail-safe shield, SUMO's own safety, the goal-aware observation
    Method("ttc_shield", EnvConfig(obs="ttc", safety="shield"), "PPO, TTC + shield"),
    Method("ttc_goal_shield", EnvConfig(obs="ttc_goal", safety="shield"), "PPO, TTC-goal + shield"),
    Method("ttc_sumo", EnvConfig(obs="ttc", safety="sumo"), "PPO, TTC + SUMO safety"),
    Method("ttc_goal", EnvConfig(obs="ttc_goal"), "PPO, TTC-goal"),
    Method("ttc_goal_scs", EnvConfig(obs="ttc_goal", safety="scs"), "PPO, TTC-goal + SCS"),
    # the shield as part of learning (issue 21): its mask, a cheaper fallback, reward terms for it
    Method("ttc_goal_mask_shield", EnvConfig(obs="ttc_goal_mask", safety="shield"), "PPO, TTC-goal + masked shield"),
    Method("ttc_goal_shield_least", EnvConfig(obs="ttc_goal", safety="shield-least"), "PPO, TTC-goal + shield-least"),
    Method(
        "ttc_goal_shield_penalty",
        EnvConfig(obs="ttc_goal", safety="shield"),
        "PPO, TTC-goal + shield, penalties",
        reward={"missed": -10.0, "intervention": -0.1},
    ),
    Method(
        "ttc_goal_mask_shield_penalty",
        EnvConfig(obs="ttc_goal_mask", safety="shield"),
        "PPO, TTC-goal + masked shield, penalties",
        reward={"missed": -10.0, "intervention": -0.1},
    ),
    # the exit (issue 21): SLOWER down to 10 m/s, so an AV can drop behind a platoon to leave
    Method(
        "ttc_goal_shield_slow",
        EnvConfig(obs="ttc_goal", safety="shield", target_speeds=SLOW_SPEEDS),
        "PPO, TTC-goal + shield, speeds 10-30",
    ),
    Method(
        "ttc_goal_shield_slow_missed",
        EnvConfig(obs="ttc_goal", safety="shield", target_speeds=SLOW_SPEEDS),
        "PPO, TTC-goal + shield, speeds 10-30, missed-exit penalty",
        reward={"missed": -10.0},
    ),
    Method(
        "ttc_goal_mask_shield_slow",
        EnvConfig(obs="ttc_goal_mask", safety="shield", target_speeds=SLOW_SPEEDS),
        "PPO, TTC-goal + masked shield, speeds 10-30",
    ),
    Method(
        "ttc_goal_mask_shield_slow_missed",
        EnvConfig(obs="ttc_goal_mask", safety="shield", target_speeds=SLOW_SPEEDS),
        "PPO, TTC-goal + masked shield, speeds 10-30, missed-exit penalty",
        reward={"missed": -10.0},
    ),
    # a blocked change toward the exit becomes slowing down (--safety shield-yield), speeds 10-30
    Method(
        "ttc_goal_yield_slow",
        EnvConfig(obs="ttc_goal", safety="shield-yield", target_speeds=SLOW_SPEEDS),
        "PPO, TTC-goal + yielding shield, speeds 10-30",
    ),
    # ... with the main road's limit as the top target, its speed reward scaled up to that limit
    Method(
        "ttc_goal_yield_limit",
        EnvConfig(obs="ttc_goal", safety="shield-yield", target_speeds=LIMIT_SPEEDS),
        "PPO, TTC-goal + yielding shield, speeds 10-33.33 (the road's limit)",
        reward={"speed_range": (20.0, LIMIT_SPEEDS[-1])},
    ),
    # ... trained twice as long (issue 21: is it undertrained?)
    Method(
        "ttc_goal_yield_limit_long",
        EnvConfig(obs="ttc_goal", safety="shield-yield", target_speeds=LIMIT_SPEEDS),
        "PPO, TTC-goal + yielding shield, speeds 10-33.33, 2x training",
        reward={"speed_range": (20.0, LIMIT_SPEEDS[-1])},
        budget=2,
    ),
    # ... under the gap-seeking shield (--safety shield-seek: a blocked change toward the exit
    # speeds up or holds into the predicted gap; SUMO's lane-change order counted)
    Method(
        "ttc_goal_seek_limit",
        EnvConfig(obs="ttc_goal", safety="shield-seek", target_speeds=LIMIT_SPEEDS),
        "PPO, TTC-goal + gap-seeking shield, speeds 10-33.33",
        reward={"speed_range": (20.0, LIMIT_SPEEDS[-1])},
    ),
):
    METHODS.register(_method.name, _method)


def paper_methods() -> tuple[str, ...]:
    """The paper's methods, in :data:`METHODS` order (``experiment ablation``'s default)."""
    return tuple(name for name, method in METHODS.items() if method.paper)


def method_labels() -> dict[str, str]:
    """Each method's label in the plots."""
    return {name: method.label for name, method in METHODS.items()}


def method_order(group: str) -> tuple[int, str]:
    """Sort key of a table group: the methods in :data:`METHODS` order, then other groups by name."""
    names = METHODS.names()
    return (names.index(group) if group in names else len(names), group)
