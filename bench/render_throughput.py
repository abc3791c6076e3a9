"""RGB rendering throughput: env steps/s and demo-render episodes/min, per render option.

    .venv/bin/python bench/render_throughput.py [--pair panda:PushCube] [--steps 40]
        [--episodes 1] [--sizes 128,64] [--procs 2] [--dataset DIR]

What is timed, per configuration (one process, one torch thread):
- ``rgb_env_steps_per_s_<cfg>``: random-action ``env.step`` of the raw ManiSkill env in
  ``obs="rgb"`` (``make_maniskill_env``; the TorchRL wrapper adds a few percent, see
  bench/env_overhead.py), after 5 warm-up steps.
- ``render_episodes_per_min_<cfg>``: the replay of ``motif-rl demos render``
  (``motif_rl.demos.render.render_pair``: reset, then per step ``set_state_dict`` +
  ``get_obs``) on ``--episodes`` stored demos, without its gzip'd HDF5 writes; the real
  ``render_pair`` is timed once for the baseline (``render_pair_episodes_per_min_<size>_both``)
  so the two can be compared.

Configurations (ManiSkill ``sensor_configs`` overrides; the recipes render the env specs'
cameras, base + wrist at 128 x 128, with ManiSkill's default sensor shader "minimal"):
- ``<size>_both``: base + wrist cameras at size x size (``--sizes``; the first is the baseline),
- ``<first>_both_default_shader``: ``shader_pack="default"`` instead of "minimal",
- ``<first>_base_only``: only ``rgb_base`` captured (a recipe with ``cameras: [rgb_base]``;
  the wrist camera is dropped from the env's sensors after its first reset),
- ``<first>_both_<N>procs``: the baseline replay in ``--procs`` processes at once (one per
  core, ``LP_NUM_THREADS=1`` each, as ``render_pairs`` runs them), episodes of all processes
  per minute of wall time.

Ends with ``RESULT`` lines (the ones above, plus ``render_speedup_<cfg>`` = episodes/min over
the baseline's) and names the fastest option. The stored demos: ``--dataset DIR`` (a state-only
dataset holding the pair), else one demo is generated into a temp dir first.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import tempfile
import time
from pathlib import Path

UIDS = {"rgb_base": "base_camera", "rgb_wrist": "wrist_camera"}


def make_rgb_env(robot: str, task: str, size: int, shader: str | None, cameras: list[str]):
    """The raw ManiSkill rgb env of the pair with ``size`` x ``size`` sensors, reset once, and
    only ``cameras`` (keys rgb_base / rgb_wrist) captured."""
    from motif_rl.envs import make_maniskill_env

    sensor_configs = {"width": size, "height": size}
    if shader:
        sensor_configs["shader_pack"] = shader
    env = make_maniskill_env(robot, task, obs="rgb", sensor_configs=sensor_configs)
    env.reset(seed=0)
    base = env.unwrapped
    keep = {UIDS[c] for c in cameras}
    for uid in [u for u in base._sensors if u not in keep]:
        base._sensors.pop(uid)  # scene.sensors is the same dict: it is no longer captured
    got = set(base.get_obs()["sensor_data"])
    if got != keep:
        raise RuntimeError(f"asked to render {sorted(keep)}, the env renders {sorted(got)}")
    return env


def env_steps_per_s(env, steps: int, warmup: int = 5) -> float:
    import torch

    space = env.unwrapped.single_action_space
    low, high = torch.as_tensor(space.low), torch.as_tensor(space.high)

    def step():
        action = (low + torch.rand_like(low) * (high - low))[None]
        _, _, terminated, truncated, _ = env.step(action)
        if bool(terminated.any() or truncated.any()):
            env.reset()

    for _ in range(warmup):
        step()
    t0 = time.perf_counter()
    for _ in range(steps):
        step()
    return steps / (time.perf_counter() - t0)


def replay_seconds(env, dataset: Path, robot: str, task: str, episodes: int) -> float:
    """Seconds to replay ``episodes`` stored episodes as ``render_pair`` does (no writes)."""
    import h5py
    from mani_skill.trajectory.utils import index_dict
    from mani_skill.utils import common

    from motif_rl.data.trajectory_file import pair_paths, read_json
    from motif_rl.demos.render import _load_group

    h5_path, js = pair_paths(dataset, robot, task)
    meta = read_json(js)
    base = env.unwrapped
    t0 = time.perf_counter()
    with h5py.File(h5_path, "r") as f:
        for k in range(episodes):
            group = f[f"traj_{k}"]
            env.reset(**meta["episodes"][k]["reset_kwargs"])
            states = _load_group(group["env_states"])
            for t in range(group["actions"].shape[0] + 1):
                base.set_state_dict(common.batch(index_dict(states, t)))
                obs = base.get_obs()
                for data in obs["sensor_data"].values():
                    common.to_numpy(data["rgb"][0])
    return time.perf_counter() - t0


def _proc_worker(args, barrier, results) -> None:
    # as motif_rl.demos.render.render_pairs' workers: one lavapipe rasteriser thread each
    os.environ["LP_NUM_THREADS"] = "1"
    import torch

    torch.set_num_threads(1)
    env = make_rgb_env(args["robot"], args["task"], args["size"], None, ["rgb_base", "rgb_wrist"])
    barrier.wait()
    results.put(
        replay_seconds(env, Path(args["dataset"]), args["robot"], args["task"], args["episodes"])
    )
    env.close()


def parallel_episodes_per_min(procs: int, **kwargs) -> float:
    """All processes start their replay together (after their env is up); episodes/min of wall."""
    ctx = mp.get_context("spawn")
    barrier, results = ctx.Barrier(procs + 1), ctx.Queue()
    workers = [
        ctx.Process(target=_proc_worker, args=(kwargs, barrier, results)) for _ in range(procs)
    ]
    for w in workers:
        w.start()
    barrier.wait(timeout=600)
    t0 = time.perf_counter()
    for _ in workers:
        results.get(timeout=1800)
    wall = time.perf_counter() - t0
    for w in workers:
        w.join()
    return 60 * procs * kwargs["episodes"] / wall


def demo_dataset(robot: str, task: str, given: str | None, tmp: str) -> Path:
    if given:
        return Path(given)
    from motif_rl.demos.record import record_pair

    t0 = time.perf_counter()
    Path(tmp).mkdir(parents=True, exist_ok=True)
    record_pair(tmp, robot, task, 1, 0)
    print(f"generated 1 {robot}/{task} demo in {time.perf_counter() - t0:.0f} s", flush=True)
    return Path(tmp)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pair", default="panda:PushCube", help="robot:Task")
    parser.add_argument("--steps", type=int, default=40, help="timed env steps per config")
    parser.add_argument("--episodes", type=int, default=1, help="replayed episodes per config")
    parser.add_argument("--sizes", default="128,64", help="camera sizes; the first is baseline")
    parser.add_argument("--procs", type=int, default=2, help="processes of the last option")
    parser.add_argument("--dataset", default=None, help="state-only dataset holding the pair")
    args = parser.parse_args()
    import torch

    torch.set_num_threads(1)
    from motif_rl.data.trajectory_file import pair_paths, read_json
    from motif_rl.demos.render import render_pair

    robot, task = args.pair.split(":")
    sizes = [int(s) for s in args.sizes.split(",")]
    first, both = sizes[0], ["rgb_base", "rgb_wrist"]
    configs = [(f"{s}_both", s, None, both) for s in sizes]
    configs += [
        (f"{first}_both_default_shader", first, "default", both),
        (f"{first}_base_only", first, None, ["rgb_base"]),
    ]
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores", flush=True)
    steps_rate, eps_rate = {}, {}
    with tempfile.TemporaryDirectory(prefix="render-bench-") as tmp:
        dataset = demo_dataset(robot, task, args.dataset, str(Path(tmp) / "demos"))
        meta = read_json(pair_paths(dataset, robot, task)[1])
        episodes = min(args.episodes, len(meta["episodes"]))
        lengths = [int(e.get("elapsed_steps") or -1) for e in meta["episodes"][:episodes]]
        print(f"replaying {episodes} {robot}/{task} episode(s) of {lengths} steps", flush=True)
        for name, size, shader, cameras in configs:
            try:
                env = make_rgb_env(robot, task, size, shader, cameras)
            except Exception as err:  # an option this SAPIEN / driver does not offer
                print(f"{name:<28} skipped: {type(err).__name__}: {err}", flush=True)
                continue
            steps_rate[name] = env_steps_per_s(env, args.steps)
            eps_rate[name] = 60 * episodes / replay_seconds(env, dataset, robot, task, episodes)
            env.close()
            print(
                f"{name:<28} env {steps_rate[name]:6.1f} steps/s | replay "
                f"{eps_rate[name]:6.2f} episodes/min ({60 / eps_rate[name]:.1f} s/episode)",
                flush=True,
            )
        t0 = time.perf_counter()
        render_pair(dataset, Path(tmp) / "rgb", robot, task, max_episodes=episodes)
        real = 60 * episodes / (time.perf_counter() - t0)
        print(f"{'render_pair (real, baseline)':<28} {real:6.2f} episodes/min (env start incl.)")
        if args.procs > 1:
            name = f"{first}_both_{args.procs}procs"
            eps_rate[name] = parallel_episodes_per_min(
                args.procs,
                robot=robot,
                task=task,
                size=first,
                dataset=str(dataset),
                episodes=episodes,
            )
            print(f"{name:<28} replay {eps_rate[name]:6.2f} episodes/min (all processes)")
    baseline = eps_rate.get(f"{first}_both")
    for name, rate in steps_rate.items():
        print(f"RESULT rgb_env_steps_per_s_{name}={rate:.2f}")
    for name, rate in eps_rate.items():
        print(f"RESULT render_episodes_per_min_{name}={rate:.3f}")
    print(f"RESULT render_pair_episodes_per_min_{first}_both={real:.3f}")
    if baseline:
        for name, rate in eps_rate.items():
            if name != f"{first}_both":
                print(f"RESULT render_speedup_{name}={rate / baseline:.2f}")
        fastest = max(eps_rate, key=eps_rate.get)
        print(f"fastest option: {fastest} ({eps_rate[fastest] / baseline:.2f}x the baseline)")


if __name__ == "__main__":
    main()
