"""TorchRL's PettingZooWrapper on the ParallelEnv in ``FlatInfos`` (docs/clients.md#torchrl):
two envs in one process (``SerialEnv``; the second on TraCI), 300 frames on the real SUMO."""

from __future__ import annotations

import pytest

pytest.importorskip("torchrl")

import torch  # noqa: E402
from torchrl.collectors import SyncDataCollector  # noqa: E402
from torchrl.envs import SerialEnv  # noqa: E402
from torchrl.envs.libs.pettingzoo import PettingZooWrapper  # noqa: E402

from ttc_sumo.envs.flat_infos import FlatInfos  # noqa: E402
from ttc_sumo.envs.ramp_merge import RampMergeEnv  # noqa: E402

pytestmark = [pytest.mark.sumo, pytest.mark.slow]

FRAMES = 300


def make() -> PettingZooWrapper:
    env = FlatInfos(RampMergeEnv("simple", obs="ttc_goal", safety="shield"))
    return PettingZooWrapper(env, use_mask=True, done_on_any=False, return_state=True)


def test_serial_env_collects_with_state_masks_and_infos():
    torch.set_num_threads(1)
    env = SerialEnv(2, make)
    collector = SyncDataCollector(env, None, frames_per_batch=FRAMES // 2, total_frames=FRAMES)
    batches = list(collector)
    collector.shutdown()
    data = torch.cat(batches, dim=-1)
    assert data.numel() == FRAMES and data.batch_size == torch.Size([2, FRAMES // 2])
    assert data["state"].shape == (2, FRAMES // 2, 392) and data["state"].dtype == torch.float32
    assert data["next", "av", "mask"].dtype == torch.bool and data["next", "av", "observation"].shape[-2:] == (4, 97)
    assert int(data["next", "done"].sum()) >= 2  # whole episodes ended (< 60 decisions each), in both envs
    assert not data["next", "av", "mask"].all()  # AVs left before their episode ended
    info = data["next", "av", "info"]
    assert info["admissible"].shape[-1] == 5 and int(info["episode_done"].sum()) >= 2
    assert torch.isfinite(info["scs_ttc_before"]).any()
