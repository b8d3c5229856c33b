"""The Ray executor on a two-node cluster (Ray's own ``cluster_utils.Cluster``: a head and a
second node, each a raylet process of its own with one CPU, on this machine): the runs spread
over both nodes and give the tables the local executor gives."""

from __future__ import annotations

import pytest

pytest.importorskip("ray")
from ray.cluster_utils import Cluster  # noqa: E402

from agents import experiment as ex  # noqa: E402
from agents.ray_executor import RayExecutor  # noqa: E402

pytestmark = [pytest.mark.sumo, pytest.mark.slow]


@pytest.fixture
def two_nodes():
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
    cluster.add_node(num_cpus=1)
    cluster.wait_for_nodes()
    yield cluster
    cluster.shutdown()


def test_runs_spread_over_two_nodes_and_give_the_local_tables(two_nodes, tmp_path, write_scenario):
    from tests.helpers import tiny_run_specs, tiny_scenario_dict

    scenario = str(write_scenario(tiny_scenario_dict()))
    local, remote = tiny_run_specs(tmp_path / "local", scenario), tiny_run_specs(tmp_path / "ray", scenario)
    ex.LocalExecutor(2).map(ex.run_training, local)
    executor = RayExecutor(address=two_nodes.address, cpus_per_run=1, progress=False)
    results = executor.map(ex.run_training, remote)
    assert executor.failed == []
    # one CPU per node and one per run: the two runs ran at the same time, one on each node
    assert len({r["_node_id"] for r in results}) == 2
    group = lambda s: s.out.parent.name  # noqa: E731
    assert ex.final_table(remote, group) == ex.final_table(local, group)
    assert ex.tidy_curves(remote, group) == ex.tidy_curves(local, group)
