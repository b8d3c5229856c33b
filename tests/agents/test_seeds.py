"""The seed schemes: independent, reproducible streams per run and purpose below the held-out
suite; the old scheme kept for runs made with it."""

from __future__ import annotations

import json
from collections import Counter

import pytest

from agents.experiment import final_eval_seed
from agents.rollout import SharedPolicyCollector
from agents.seeds import HELDOUT_SEED, episode_seed, episode_seeds, policy_seed
from agents.train_config import TrainConfig, saved_train_config

PURPOSES = ("train", "eval", "final")


def test_streams_of_runs_and_purposes_are_independent_and_below_the_suite():
    seeds = {(r, p): [episode_seed(r, p, k) for k in range(2000)] for r in range(10) for p in PURPOSES}
    every = [s for v in seeds.values() for s in v]
    assert all(0 <= s < HELDOUT_SEED for s in every)
    # 60,000 draws from 10^9 seeds: ~1.8 shared by chance (birthday), never a shifted copy
    assert sum(n - 1 for n in Counter(every).values()) <= 10
    assert not set(seeds[(1, "train")]) & set(seeds[(0, "train")])  # the offset scheme shared 1999 of them
    assert seeds[(0, "train")] != seeds[(0, "eval")][: len(seeds[(0, "train")])]
    assert len({policy_seed(r) for r in range(1000)}) == 1000
    assert all(0 <= policy_seed(r) < 2**31 for r in range(1000))


def test_streams_are_reproducible_from_the_run_seed():
    assert [episode_seed(7, "train", k) for k in range(5)] == [episode_seeds(7, "train")(k) for k in range(5)]
    assert episode_seed(7, "train", 123) == episode_seed(7, "train", 123) != episode_seed(8, "train", 123)
    assert policy_seed(7) == policy_seed(7) != policy_seed(8)


def test_the_offset_scheme_is_the_old_arithmetic():
    assert [episode_seed(5, p, 3, "offset") for p in PURPOSES] == [8, 10_000_008, 20_000_008]
    assert policy_seed(5, "offset") == 5


def test_new_runs_use_streams_saved_old_ones_keep_offset():
    assert TrainConfig().seed_scheme == "streams"
    legacy = TrainConfig(seed=3).model_dump()
    del legacy["seed_scheme"]  # a config.json written before the schemes
    assert saved_train_config(legacy).seed_scheme == "offset"
    assert saved_train_config(TrainConfig(seed=3).model_dump()).seed_scheme == "streams"
    assert json.loads(TrainConfig().model_dump_json())["seed_scheme"] == "streams"
    # final evaluations: the held-out suite's first episodes, or the old offset
    assert final_eval_seed(TrainConfig(seed=3)) == HELDOUT_SEED
    assert final_eval_seed(saved_train_config(legacy)) == 20_000_003
    with pytest.raises(ValueError, match="seed_scheme"):
        TrainConfig(seed_scheme="shifted")


def test_the_collector_seeds_episodes_from_its_stream():
    streams = SharedPolicyCollector(None, episode_seeds(3, "train"), gamma=0.99)  # type: ignore[arg-type]
    assert [streams.episode_seed(k) for k in range(3)] == [episode_seed(3, "train", k) for k in range(3)]
    legacy = SharedPolicyCollector(None, 3, gamma=0.99)  # type: ignore[arg-type]
    assert [legacy.episode_seed(k) for k in range(3)] == [3, 4, 5]
