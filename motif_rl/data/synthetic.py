"""A synthetic demonstration dataset in the trajectory format (for tests and the CPU path).

``write_synthetic_dataset(dir, seed=0)`` writes ``dir/manifest.json`` and, per pair,
``dir/<robot>/<Task>.h5`` + ``.json`` as ManiSkill's ``RecordEpisode`` would on a motif-rl
variant env (obs mode ``state_dict``, the robot's ``pd_joint_pos``), deterministic in
``seed``. No simulator is involved: TCP paths are smooth minimum-jerk curves through a
per-task template of waypoints, executed from a random start pose and scaled by the
robot's workspace, so the same task is the same *canonical* motion on every robot (KTC
maps them onto each other up to noise). Joint trajectories are smooth curves of the right
size per robot; they are not kinematically consistent with the TCP path.

>>> from motif_rl.data.synthetic import write_synthetic_dataset
>>> write_synthetic_dataset(
...     "/tmp/syn", robots=["panda", "xarm6"], tasks=["PushCube"], episodes_per_pair=4
... )
"""

from __future__ import annotations

import zlib
from pathlib import Path

import h5py
import numpy as np

from motif_rl.data.trajectory_file import FORMAT_VERSION, MANIFEST, pair_paths, progress
from motif_rl.io import atomic_output, atomic_write_json

CONTROL_FREQ = 20  # Hz, ManiSkill's default control frequency


def _rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _mat_to_quat(m: np.ndarray) -> np.ndarray:
    import torch

    from motif_rl.canonical import matrix_to_quat

    return matrix_to_quat(torch.as_tensor(m, dtype=torch.float64)).numpy()


def _task_template(task: str) -> tuple[np.ndarray, np.ndarray]:
    """Waypoint offsets (W, 3) in units of the workspace scale, and yaw offsets (W,), per task."""
    rng = np.random.default_rng(zlib.crc32(task.encode()))
    w = 4
    offsets = np.cumsum(rng.uniform(-0.12, 0.12, size=(w, 3)), axis=0)
    offsets[0] = 0.0
    offsets[1, 2] = -abs(offsets[1, 2]) - 0.08  # go down to the object first
    yaws = np.concatenate(([0.0], np.cumsum(rng.uniform(-0.4, 0.4, size=w - 1))))
    return offsets, yaws


def _min_jerk(points: np.ndarray, n: int) -> np.ndarray:
    """(W, D) waypoints -> (n, D) minimum-jerk path through them (equal time per segment)."""
    s = np.linspace(0.0, len(points) - 1, n)
    seg = np.minimum(s.astype(int), len(points) - 2)
    u = s - seg
    blend = 10 * u**3 - 15 * u**4 + 6 * u**5
    return points[seg] + (points[seg + 1] - points[seg]) * blend[:, None]


def synthetic_episode(
    robot: str, task: str, rng: np.random.Generator, num_steps: int, *, pose_noise: float = 0.0
) -> dict[str, np.ndarray]:
    """Arrays of one synthetic episode with ``num_steps`` actions (T)."""
    from motif_rl.canonical import approach_alignment
    from motif_rl.embodiment import get_embodiment
    from motif_rl.envs.spec import MAX_TASK_ENTITIES, load_pair_spec

    spec = get_embodiment(robot)
    T, n = num_steps, num_steps + 1
    lo, hi = np.array(spec.workspace_low), np.array(spec.workspace_high)
    start = lo + (hi - lo) * np.array(
        [rng.uniform(0.3, 0.7), rng.uniform(0.3, 0.7), rng.uniform(0.45, 0.7)]
    )
    yaw0 = rng.uniform(-np.pi / 3, np.pi / 3)
    offsets, yaws = _task_template(task)
    scale = spec.workspace_scale * rng.uniform(0.9, 1.1)
    way = start + (_rot_z(yaw0) @ (offsets * scale).T).T
    pos = _min_jerk(way, n)
    yaw = _min_jerk((yaw0 + yaws)[:, None], n)[:, 0]
    align_t = approach_alignment(spec.approach_axis).double().numpy().T
    rots = np.stack([_rot_z(a) @ _rot_x(np.pi) @ align_t for a in yaw])  # approach axis points down
    tcp = np.concatenate((pos, _mat_to_quat(rots)), -1)
    if pose_noise:
        tcp[:, :3] += rng.normal(0.0, pose_noise, size=(n, 3))

    t = np.linspace(0.0, 1.0, n)[:, None]
    J = spec.num_joints
    freq = rng.uniform(0.5, 2.0, size=(1, J))
    phase = rng.uniform(0, 2 * np.pi, size=(1, J))
    qpos = (
        np.array(spec.rest_qpos)[None]
        + 0.3 * np.sin(2 * np.pi * freq * t + phase)
        - 0.3 * np.sin(phase)
    )
    grasp_at = n // 3
    closed = np.arange(n) >= grasp_at
    qpos[:, spec.num_arm_joints :] = np.where(closed[:, None], 0.0, 0.04)
    qvel = np.gradient(qpos, 1.0 / CONTROL_FREQ, axis=0)
    gripper = np.where(closed[1:], spec.gripper_closed, spec.gripper_open)
    actions = np.concatenate((qpos[1:, : spec.num_arm_joints], gripper[:, None]), -1)

    pair = load_pair_spec(robot, task)
    task_state = np.zeros((n, MAX_TASK_ENTITIES, 7))
    ident = np.array([1.0, 0.0, 0.0, 0.0])
    obj = np.where(
        closed[:, None], pos - np.array([0.0, 0.0, 0.02]), way[1] - np.array([0.0, 0.0, 0.02])
    )
    task_state[:, 0] = np.concatenate((obj, np.broadcast_to(ident, (n, 4))), -1)
    for e in range(1, len(pair.entities)):
        task_state[:, e] = np.concatenate((way[-1] + 0.01 * e, ident))
    success = np.zeros(T, dtype=bool)
    success[-1] = True
    return {
        "actions": actions.astype(np.float32),
        "qpos": qpos.astype(np.float32),
        "qvel": qvel.astype(np.float32),
        "tcp_pose": tcp.astype(np.float32),
        "task_state": task_state.astype(np.float32),
        "success": success,
        "terminated": success.copy(),
        "truncated": np.zeros(T, dtype=bool),
        "progress": progress(T),
    }


def write_pair_file(
    out_dir: str | Path,
    robot: str,
    task: str,
    episodes: list[dict[str, np.ndarray]],
    seeds: list[int],
    *,
    rgb: bool = False,
    rgb_size: int = 16,
) -> Path:
    """Write ``out_dir/<robot>/<task>.h5`` + ``.json`` in the trajectory format (atomic per
    file, h5 first)."""
    from motif_rl.embodiment import get_embodiment
    from motif_rl.envs.spec import load_pair_spec

    spec, pair = get_embodiment(robot), load_pair_spec(robot, task)
    h5_path, json_path = pair_paths(out_dir, robot, task)
    meta_eps = []
    with atomic_output(h5_path) as tmp_h5, h5py.File(tmp_h5, "w") as f:
        for i, (ep, seed) in enumerate(zip(episodes, seeds)):
            g = f.create_group(f"traj_{i}")
            T = ep["actions"].shape[0]
            g["actions"] = ep["actions"]
            for flag in ("terminated", "truncated", "success"):
                g[flag] = ep[flag]
            g["progress"] = ep["progress"]
            g["obs/agent/qpos"] = ep["qpos"]
            g["obs/agent/qvel"] = ep["qvel"]
            g["obs/extra/motif_tcp_pose"] = ep["tcp_pose"]
            g["obs/extra/motif_task_state"] = ep["task_state"]
            g["obs/extra/is_grasped"] = np.zeros(T + 1, dtype=bool)  # one of upstream's own extras
            base = np.concatenate((spec.base_position, [1.0, 0, 0, 0], np.zeros(6)))
            g[f"env_states/articulations/{spec.robot_uid}"] = np.concatenate(
                (np.tile(base, (T + 1, 1)), ep["qpos"], ep["qvel"]), -1
            ).astype(np.float32)
            for e, name in enumerate(pair.entities):
                g[f"env_states/actors/{name}"] = np.concatenate(
                    (ep["task_state"][:, e], np.zeros((T + 1, 6))), -1
                ).astype(np.float32)
            if rgb:
                r = np.random.default_rng(seed)
                g["obs/sensor_data/base_camera/rgb"] = r.integers(
                    0, 256, size=(T + 1, rgb_size, rgb_size, 3), dtype=np.uint8
                )
            meta_eps.append(
                {
                    "episode_id": i,
                    "episode_seed": seed,
                    "reset_kwargs": {"seed": seed},
                    "control_mode": spec.control_mode,
                    "elapsed_steps": T,
                    "success": bool(ep["success"][-1]),
                }
            )
    meta = {
        "env_info": {
            "env_id": pair.gym_id,
            "env_kwargs": {
                "obs_mode": "rgb" if rgb else "state_dict",
                "control_mode": spec.control_mode,
                "render_mode": None,
                "sim_backend": "physx_cpu",
            },
            "max_episode_steps": pair.max_episode_steps,
        },
        "commit_info": None,
        "episodes": meta_eps,
        "motif": {
            "format_version": FORMAT_VERSION,
            "robot": robot,
            "task": task,
            "instruction": pair.instruction,
            "control_mode": spec.control_mode,
        },
    }
    atomic_write_json(json_path, meta, indent=1, newline=False)
    return h5_path


def write_synthetic_dataset(
    out_dir: str | Path,
    *,
    robots: list[str] | None = None,
    tasks: list[str] | None = None,
    episodes_per_pair: int | dict[str, int] = 10,
    min_steps: int = 40,
    max_steps: int = 80,
    seed: int = 0,
    rgb: bool = False,
    pose_noise: float = 0.0,
) -> Path:
    """Write a synthetic dataset and return ``out_dir``.

    ``episodes_per_pair`` may be a dict ``{"robot/Task": n}`` (pairs not named get none).
    """
    from motif_rl.embodiment import list_embodiments
    from motif_rl.envs.spec import list_tasks
    from motif_rl.seeds import demo_seed

    if not 1 <= min_steps <= max_steps:
        raise ValueError(f"need 1 <= min_steps <= max_steps, got {min_steps}, {max_steps}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    robots, tasks = robots or list_embodiments(), tasks or list_tasks()
    manifest = {
        "format_version": 1,
        "generator": "motif_rl.data.synthetic",
        "seed": seed,
        "pairs": {},
    }
    for r_i, robot in enumerate(robots):
        for t_i, task in enumerate(tasks):
            name = f"{robot}/{task}"
            n_eps = (
                episodes_per_pair.get(name, 0)
                if isinstance(episodes_per_pair, dict)
                else episodes_per_pair
            )
            if n_eps <= 0:
                continue
            rng = np.random.default_rng([seed, r_i, t_i])
            lengths = rng.integers(min_steps, max_steps + 1, size=n_eps)
            eps = [
                synthetic_episode(robot, task, rng, int(T), pose_noise=pose_noise) for T in lengths
            ]
            seeds = [demo_seed(seed, k) for k in range(n_eps)]
            write_pair_file(out, robot, task, eps, seeds, rgb=rgb)
            manifest["pairs"][name] = {
                "h5": f"{robot}/{task}.h5",
                "json": f"{robot}/{task}.json",
                "episodes": n_eps,
                "seeds": seeds,
            }
    atomic_write_json(out / MANIFEST, manifest, indent=1, newline=False)
    return out
