"""The same small ablation with the local process pool and with Ray (a benchmark, not a test).

    pip install -e ".[ray]"
    python benchmarks/bench_executors.py --runs 4 --timesteps 3840

``--runs`` short trainings on ``simple`` (TTC + SCS, seeds 0..runs-1, Table 1's
hyper-parameters but ``--timesteps`` each, one evaluation) are trained twice into fresh
temporary directories: by ``LocalExecutor(2)`` and by ``RayExecutor`` on a local Ray
instance with 2 CPUs (its start and shutdown included in its wall time, as a user pays
them). Prints both wall times and Ray's overhead (target <= 10 % on 2 cores), then the
paper-scale estimate as arithmetic: runs x measured minutes per run / cores.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from agents.experiment import LocalExecutor, ablation_specs, run_training
from agents.ray_executor import RayExecutor


def _wall(executor, specs) -> float:
    t = time.perf_counter()
    executor.map(run_training, specs)
    return time.perf_counter() - t


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--runs", type=int, default=4)
    p.add_argument("--timesteps", type=int, default=3840)
    args = p.parse_args()
    walls = {}
    for name, make in (("local", lambda: LocalExecutor(2)), ("ray", lambda: RayExecutor(num_cpus=2, progress=False))):
        with tempfile.TemporaryDirectory() as tmp:
            specs = ablation_specs(
                "simple", args.runs, Path(tmp), timesteps=args.timesteps, methods=("ttc_scs",),
                eval_every=args.timesteps, eval_episodes=2,
            )  # fmt: skip
            walls[name] = _wall(make(), specs)
    overhead = walls["ray"] / walls["local"] - 1
    print(f"{args.runs} runs x {args.timesteps} timesteps on simple (ttc_scs), 2 at a time:")
    print(f"  LocalExecutor(2)        {walls['local']:7.1f} s")
    print(f"  RayExecutor(num_cpus=2) {walls['ray']:7.1f} s   overhead {100 * overhead:+.1f} %")
    per_run = (walls["ray"] - walls["local"]) / args.runs * 2  # 2 runs at a time
    print(
        f"  Ray's extra time per run: {per_run:.1f} s (its start, and a fresh worker process per run); "
        f"on the experiments' 5-10 min runs that is {100 * per_run / 600:.1f}-{100 * per_run / 300:.1f} %"
    )
    # The paper's study and the safety rows: 3 methods x 2 tasks x 10 seeds + the 5-threshold sweep
    # + 3 x 2 x 10 + 2 x 2 x 5 safety-layer runs; minutes per run measured in results/runs.
    runs, minutes = 60 + 5 + 60 + 20, 8.0
    print(
        f"paper-scale estimate: {runs} runs x {minutes:g} min per run (a 2-run-at-a-time average here) "
        f"/ 64 cores = {runs * minutes / 64:.0f} min on 64 cores, against {runs * minutes / 2 / 60:.1f} h on 2"
    )


if __name__ == "__main__":
    main()
