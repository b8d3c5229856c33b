"""Golden check for refactors: capture what the code produces, then compare two captures.

    python tools/golden.py capture OUT_DIR     # run the fixed set of commands, write their outputs
    python tools/golden.py compare A B         # byte-compare two captures (exit 1 on a difference)

A capture holds: ``ttc-sumo run/eval --json`` outputs (every observation, safety layer, the
reference policies and shipped controllers, both reset modes), ``--save-trace`` traces, a full
per-step dump of the PettingZoo API (observations, rewards, terminations, infos), two short
trainings (their ``metrics.csv``, ``train_episodes.csv`` and policy weights), and the committed
tables rebuilt from ``results/runs`` (``experiment --report-only``). Wall-clock fields are
dropped before comparing; everything else must be identical. A behaviour-preserving refactor
passes with no difference.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import pickle
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CTRL = ROOT / "results" / "controllers"

RUNS: dict[str, list[str]] = {
    "simple_random_none": ["run", "--scenario", "simple", "--policy", "random", "--episodes", "3", "--seed", "3"],
    "simple_random_scs": ["run", "--scenario", "simple", "--obs", "ttc", "--safety", "scs", "--episodes", "3"],
    "simple_random_scsbrake": [
        "run",
        "--scenario",
        "simple",
        "--obs",
        "ttc",
        "--safety",
        "scs-brake",
        "--episodes",
        "2",
    ],
    "simple_random_shield_goal": ["run", "--obs", "ttc_goal", "--safety", "shield", "--episodes", "3", "--seed", "11"],
    "hard_random_shield": ["run", "--scenario", "hard", "--obs", "ttc", "--safety", "shield", "--episodes", "3"],
    "hard_random_sumo": ["run", "--scenario", "hard", "--obs", "ttc", "--safety", "sumo", "--episodes", "2"],
    "hard_idle_scs": [
        "run",
        "--scenario",
        "hard",
        "--policy",
        "idle",
        "--obs",
        "ttc",
        "--safety",
        "scs",
        "--episodes",
        "2",
    ],
    "single_idle_shield": ["run", "--scenario", "single", "--policy", "idle", "--safety", "shield", "--episodes", "2"],
    "simple_sumo": ["run", "--scenario", "simple", "--policy", "sumo", "--episodes", "2"],
    "hard_sumo": ["run", "--scenario", "hard", "--policy", "sumo", "--episodes", "1"],
    "simple_ctrl_goal_shield": ["run", "--policy", f"ppo:{CTRL / 'simple_ttc_goal_shield.zip'}", "--episodes", "3"],
    "hard_ctrl_goal_shield": [
        "run",
        "--scenario",
        "hard",
        "--policy",
        f"ppo:{CTRL / 'hard_ttc_goal_shield.zip'}",
        "--episodes",
        "2",
    ],
    "hard_ctrl_scs": ["run", "--scenario", "hard", "--policy", f"ppo:{CTRL / 'hard_ttc_scs.zip'}", "--episodes", "2"],
    "simple_ctrl_kinematic": ["run", "--policy", f"ppo:{CTRL / 'simple_kinematic.zip'}", "--episodes", "2"],
    "hard_ctrl_sumo_safety": [
        "run",
        "--scenario",
        "hard",
        "--policy",
        f"ppo:{CTRL / 'hard_ttc_sumo.zip'}",
        "--episodes",
        "2",
    ],
    "simple_ctrl_threshold": [
        "run",
        "--policy",
        f"ppo:{CTRL / 'simple_ttc_scs.zip'}",
        "--ttc-threshold",
        "1",
        "--episodes",
        "2",
    ],
    "simple_fast_shield": ["run", "--obs", "ttc", "--safety", "shield", "--reset", "fast", "--episodes", "4"],
    "hard_fast_scs": [
        "run",
        "--scenario",
        "hard",
        "--obs",
        "ttc",
        "--safety",
        "scs",
        "--reset",
        "fast",
        "--episodes",
        "3",
    ],
    "eval_hard_kinematic": ["eval", "--model", str(CTRL / "hard_kinematic.zip"), "--episodes", "2"],
    "eval_simple_shield": ["eval", "--model", str(CTRL / "simple_ttc_shield.zip"), "--episodes", "2", "--seed", "7"],
}
TRACES: dict[str, list[str]] = {
    "simple_scs": ["run", "--obs", "ttc", "--safety", "scs", "--episodes", "2", "--seed", "5"],
    "hard_shield": [
        "run",
        "--scenario",
        "hard",
        "--obs",
        "ttc",
        "--safety",
        "shield",
        "--episodes",
        "1",
        "--seed",
        "2",
    ],
}
TRAININGS: dict[str, list[str]] = {
    "simple_ttc_scs": [
        "train",
        "--scenario",
        "simple",
        "--obs",
        "ttc",
        "--safety",
        "scs",
        "--timesteps",
        "512",
        "--n-steps",
        "16",
        "--n-envs",
        "16",
        "--eval-every",
        "256",
        "--eval-episodes",
        "1",
        "--seed",
        "3",
    ],
    "hard_goal_shield_workers": [
        "train",
        "--scenario",
        "hard",
        "--obs",
        "ttc_goal",
        "--safety",
        "shield",
        "--timesteps",
        "512",
        "--n-steps",
        "16",
        "--n-envs",
        "16",
        "--eval-every",
        "512",
        "--eval-episodes",
        "1",
        "--seed",
        "4",
        "--workers",
        "2",
    ],
}
HELP = ["", "run", "eval", "train", "experiment", "replay", "report", "netgen", "export"]
#: Keys whose values are wall-clock measurements, not behaviour.
VOLATILE = {"wall_time", "wall_time_s", "elapsed", "created", "seconds", "node", "host", "ray_node", "provenance"}


def _cli(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "ttc_sumo_cli", *args]
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    if proc.returncode not in (0,):
        raise SystemExit(f"failed ({proc.returncode}): {' '.join(args)}\n{proc.stderr[-3000:]}")
    return proc


def _api_dump(out: Path) -> None:
    """Every step of a few episodes through the Python API (obs hashed, infos as they are)."""
    code = r"""
import hashlib, json, sys
import numpy as np
from ttc_sumo import RampMergeEnv
out = []
CASES = [("simple", {"obs": "ttc", "safety": "scs"}, 1), ("hard", {"obs": "ttc_goal", "safety": "shield"}, 2),
         ("simple", {"obs": "kinematic"}, 3), ("hard", {"obs": "ttc", "safety": "sumo"}, 4)]
h = lambda obs: {a: hashlib.sha1(o.tobytes()).hexdigest() for a, o in sorted(obs.items())}
for scenario, kw, seed in CASES:
    env = RampMergeEnv(scenario, **kw)
    rng = np.random.default_rng(seed)
    obs, infos = env.reset(seed=seed)
    rec = {"reset": [h(obs), infos]}
    steps = []
    while env.agents:
        acts = {a: int(rng.integers(0, 5)) for a in env.agents}
        obs, rew, term, trunc, infos = env.step(acts)
        steps.append([h(obs), rew, term, trunc, infos])
    rec["steps"] = steps
    out.append(rec)
    env.close()
json.dump(out, sys.stdout, sort_keys=True, default=str)
"""
    proc = subprocess.run([sys.executable, "-c", code], cwd=out, capture_output=True, text=True)
    if proc.returncode:
        raise SystemExit(f"API dump failed:\n{proc.stderr[-3000:]}")
    (out / "api_dump.json").write_text(proc.stdout)


def _weights_digest(model_zip: Path) -> str:
    import torch

    with zipfile.ZipFile(model_zip) as z, z.open("policy.pth") as f:
        state = torch.load(f, map_location="cpu", weights_only=True)
    h = hashlib.sha256()
    for k in sorted(state):
        h.update(k.encode())
        h.update(state[k].numpy().tobytes())
    return h.hexdigest()


def capture(out: Path) -> None:
    if out.exists():
        raise SystemExit(f"{out} exists; give a new directory")
    (out / "json").mkdir(parents=True)
    work = out / "work"
    work.mkdir()
    for name, args in RUNS.items():
        _cli([*args, "--json", str(out / "json" / f"{name}.json")], work)
        print("run", name, flush=True)
    for name, args in TRACES.items():
        _cli([*args, "--save-trace", str(out / "traces" / name)], work)
        print("trace", name, flush=True)
    _api_dump(out)
    print("api", flush=True)
    for name, args in TRAININGS.items():
        d = work / "train" / name
        _cli([*args, "--out", str(d)], work)
        dest = out / "train" / name
        dest.mkdir(parents=True)
        for f in ("metrics.csv", "train_episodes.csv"):
            if (d / f).exists():  # no training episode may finish in a tiny run
                shutil.copy(d / f, dest / f)
        (dest / "weights.sha256").write_text(_weights_digest(d / "model.zip") + "\n")
        print("train", name, flush=True)
    runs = work / "runs"
    shutil.copytree(ROOT / "results" / "runs", runs)
    tables = out / "tables"
    for args in (["ablation", "--task", "simple"], ["ablation", "--task", "hard"], ["thresholds", "--seeds", "2"]):
        _cli(["experiment", *args, "--report-only", "--runs", str(runs), "--results", str(tables)], work)
    print("tables", flush=True)
    helps = {h: _cli([*([h] if h else []), "--help"], work).stdout for h in HELP}
    (out / "help.json").write_text(json.dumps(helps, indent=1))
    shutil.rmtree(work)


def _normalised(path: Path) -> bytes:
    data = path.read_bytes()
    if path.suffix == ".json":  # the controllers' paths name the checkout
        data = re.sub(rb'ppo:[^"]*?/results/controllers/', b"ppo:results/controllers/", data)
        return json.dumps(_drop_volatile(json.loads(data)), sort_keys=True).encode()
    if path.suffix == ".jsonl":
        return b"\n".join(
            json.dumps(_drop_volatile(json.loads(line)), sort_keys=True).encode() for line in data.splitlines() if line
        )
    if path.suffix == ".png":  # matplotlib embeds its version and the date; compare the pixels
        from PIL import Image

        return pickle.dumps(Image.open(path).tobytes())
    return data


def _drop_volatile(x):
    if isinstance(x, dict):
        return {k: _drop_volatile(v) for k, v in x.items() if k not in VOLATILE}
    if isinstance(x, list):
        return [_drop_volatile(v) for v in x]
    return x


def compare(a: Path, b: Path) -> int:
    files_a = {p.relative_to(a) for p in a.rglob("*") if p.is_file()}
    files_b = {p.relative_to(b) for p in b.rglob("*") if p.is_file()}
    bad = 0
    for p in sorted(files_a ^ files_b):
        print(f"only in {'A' if p in files_a else 'B'}: {p}")
        bad += 1
    for p in sorted(files_a & files_b):
        if p.name == "help.json":
            if (a / p).read_bytes() != (b / p).read_bytes():
                print(f"note: --help texts differ ({p}); not behaviour, review by hand")
            continue
        if _normalised(a / p) != _normalised(b / p):
            print(f"differs: {p}")
            bad += 1
    print(f"{len(files_a & files_b)} files compared, {bad} difference(s)")
    return 1 if bad else 0


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("capture")
    c.add_argument("out", type=Path)
    d = sub.add_parser("compare")
    d.add_argument("a", type=Path)
    d.add_argument("b", type=Path)
    args = p.parse_args()
    if args.cmd == "capture":
        capture(args.out.resolve())
        return 0
    return compare(args.a, args.b)


if __name__ == "__main__":
    sys.exit(main())
