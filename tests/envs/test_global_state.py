"""The whole PettingZoo surface: the spaces dicts and the global state for centralised critics."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium import spaces

from ttc_sumo.envs.global_state import global_state, state_space


def test_the_global_state_by_hand():
    box = spaces.Box(-1.0, 1.0, (3,), np.float32)
    s = global_state(["a", "b"], ["b"], {"a": np.full(3, 0.5), "b": np.array([0.1, 0.2, 0.3])}, 3)
    # a has left: zeros and flag 0, even though its last observation is still known
    np.testing.assert_allclose(s, [0, 0, 0, 0.1, 0.2, 0.3, 0, 1], rtol=0, atol=1e-7)
    space = state_space(box, 2)
    assert space.shape == (8,) and space.contains(s)
    assert list(space.low[-2:]) == [0, 0] and list(space.high[-2:]) == [1, 1]
    # an observation space that excludes 0 still holds the zeros of a departed AV
    assert state_space(spaces.Box(0.2, 1.0, (2,), np.float32), 1).contains(np.zeros(3, np.float32))


@pytest.mark.sumo
@pytest.mark.parametrize("obs", ["kinematic", "ttc"])
def test_the_state_has_every_av_in_its_slot_for_a_whole_episode(make_env, obs):
    env = make_env("simple", obs=obs, safety="scs")
    assert set(env.observation_spaces) == set(env.action_spaces) == set(env.possible_agents)
    assert env.observation_spaces["av_0"] == env.observation_space("av_0")
    n, d = len(env.possible_agents), int(np.prod(env.observation_space("av_0").shape))
    assert env.state_space.shape == (n * d + n,)
    assert not env.state().any()  # before the first reset
    obs_now, _ = env.reset(seed=5)
    rng = np.random.default_rng(0)
    departed: set[str] = set()
    while env.agents:
        s = env.state()
        assert s.shape == env.state_space.shape and env.state_space.contains(s)
        for i, a in enumerate(env.possible_agents):
            slot = s[i * d : (i + 1) * d]
            if a in env.agents:
                np.testing.assert_array_equal(slot, obs_now[a].ravel())
                assert s[n * d + i] == 1.0
            else:
                assert not slot.any() and s[n * d + i] == 0.0
        obs_now, _, term, trunc, _ = env.step({a: int(rng.integers(5)) for a in env.agents})
        departed |= {a for a in term if term[a] or trunc[a]}
    assert departed == set(env.possible_agents) and not env.state()[n * d :].any()
