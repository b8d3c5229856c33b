"""Cost of an ``rgb_array`` frame: the road alone vs the road with 20 vehicles, in one process.

    python benchmarks/bench_render.py --frames 200

Prints ms per frame and the ratio of the two (the machine may be busy: only the ratio of runs
in the same process is meaningful). The renderer's target is a few ms per frame (< 5 ms with
20 vehicles on this 2-core machine), so that recording a replay costs less than simulating it.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from ttc_sumo.viz.render import AV_GREEN, ENV_BLUE, OBSTACLE_RED, SCS_ORANGE, TopDownRenderer

NET = Path(__file__).resolve().parents[1] / "sumo_nets" / "ramp_merge" / "ramp_merge.net.xml"


def per_frame(renderer: TopDownRenderer, n_vehicles: int, frames: int) -> float:
    """Best-of-3 seconds per frame of ``n_vehicles`` random vehicles on the road."""
    rng = np.random.default_rng(0)
    xy = np.stack([rng.uniform(0, 1100, n_vehicles), rng.choice([-1.6, -4.8, -8.0], n_vehicles)], axis=1)
    cols = np.array([AV_GREEN, ENV_BLUE, OBSTACLE_RED, SCS_ORANGE] * 5, np.uint8)[:n_vehicles]
    heading, length = rng.uniform(-0.2, 0.2, n_vehicles), np.full(n_vehicles, 5.0)
    renderer.render(xy, heading, length, 1.8, cols)  # warm-up
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(frames):
            renderer.render(xy, heading, length, 1.8, cols)
        best = min(best, (time.perf_counter() - t0) / frames)
    return best


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--frames", type=int, default=200)
    args = p.parse_args()
    renderer = TopDownRenderer(NET)
    road = per_frame(renderer, 0, args.frames)
    busy = per_frame(renderer, 20, args.frames)
    print(f"{'frame':<22} {'ms':>8}")
    print(f"{'road only':<22} {road * 1e3:>8.2f}")
    print(f"{'road + 20 vehicles':<22} {busy * 1e3:>8.2f}")
    print(f"ratio (20 vehicles / road only): {busy / road:.2f}")


if __name__ == "__main__":
    main()
