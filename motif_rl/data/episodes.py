"""One demonstration episode as a TensorDict of T + 1 steps (native, unpadded dims).

Row layout (T actions, T + 1 observations)::

    row t      :  0        1        ...   T-1        T
    obs        :  o_0      o_1      ...   o_{T-1}    o_T         (1)
    action     :  a_0      a_1      ...   a_{T-1}    a_{T-1}*    (2)
    progress   :  0        1/T      ...   (T-1)/T    1
    done       :  F        F        ...   F          T           (3)
    terminated :  F        term_0   ...   term_{T-2} term_{T-1}  (4)

(1) proprio, tcp_pose, task_state, rgb; (2) * copy: the last row has no real action;
(3) marks the final row, = episode end; (4) row t: the env terminated on reaching o_t.

A row "has a real action" iff it is not ``done``: windows use ``~done`` for the action
chunk mask. ``truncated`` and ``success`` are shifted like ``terminated``.
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict

from motif_rl import keys
from motif_rl.data.trajectory_file import CAMERAS, EpisodeInfo, PairFile


def _shift(flags: np.ndarray) -> torch.Tensor:
    """(T,) per-transition flags -> (T+1, 1) per-row flags (row 0 False)."""
    out = torch.zeros(flags.shape[0] + 1, 1, dtype=torch.bool)
    out[1:, 0] = torch.from_numpy(flags.astype(bool))
    return out


def episode_tensordict(
    arrays: dict[str, np.ndarray],
    *,
    robot_id: int,
    task_id: int,
    instruction_id: int,
    episode_index: int,
    seed: int,
    num_entities: int,
) -> TensorDict:
    """Build the (T+1,) TensorDict of one episode from :func:`read_episode_arrays` output."""
    T = arrays["actions"].shape[0]
    n = T + 1
    actions = torch.from_numpy(np.asarray(arrays["actions"], dtype=np.float32))
    actions = torch.cat((actions, actions[-1:]), 0)  # (T+1, A): last row repeats a_{T-1}
    task_state = torch.from_numpy(np.asarray(arrays["task_state"], dtype=np.float32))
    mask = torch.zeros(n, task_state.shape[1], dtype=torch.bool)
    mask[:, :num_entities] = True
    done = torch.zeros(n, 1, dtype=torch.bool)
    done[-1] = True

    def full(v: int) -> torch.Tensor:
        return torch.full((n,), v, dtype=torch.int64)

    td = {
        keys.PROPRIO: torch.from_numpy(
            np.concatenate((arrays["qpos"], arrays["qvel"]), -1).astype(np.float32)
        ),
        keys.TCP_POSE: torch.from_numpy(np.asarray(arrays["tcp_pose"], dtype=np.float32)),
        keys.TASK_STATE: task_state,
        keys.TASK_STATE_MASK: mask,
        keys.ACTION: actions,
        keys.PROGRESS: torch.from_numpy(np.asarray(arrays["progress"], dtype=np.float32)),
        keys.DONE: done,
        keys.TERMINATED: _shift(arrays["terminated"]),
        keys.TRUNCATED: _shift(arrays["truncated"]),
        keys.SUCCESS: _shift(arrays["success"]),
        keys.ROBOT_ID: full(robot_id),
        keys.TASK_ID: full(task_id),
        keys.INSTRUCTION_ID: full(instruction_id),
        keys.EPISODE_ID: full(episode_index),
        keys.EPISODE_SEED: full(seed),
    }
    for cam, key in CAMERAS.items():
        if f"rgb/{cam}" in arrays:
            td[key] = torch.from_numpy(np.ascontiguousarray(arrays[f"rgb/{cam}"], dtype=np.uint8))
    return TensorDict(td, batch_size=[n])


def read_episode(
    pair: PairFile,
    episode: EpisodeInfo,
    episode_index: int,
    *,
    h5_file=None,
    cameras: tuple[str, ...] | None = None,
) -> TensorDict:
    """Read one episode of ``pair`` as a (T+1,) TensorDict (``episode_index`` = its EPISODE_ID)."""
    import h5py

    from motif_rl.data.trajectory_file import read_episode_arrays
    from motif_rl.embodiment import robot_index
    from motif_rl.envs.spec import instruction_index, list_tasks, load_pair_spec

    cams = pair.cameras if cameras is None else cameras
    f = h5_file if h5_file is not None else h5py.File(pair.h5_path, "r")
    try:
        arrays = read_episode_arrays(f, pair, episode, cameras=cams)
    finally:
        if h5_file is None:
            f.close()
    return episode_tensordict(
        arrays,
        robot_id=robot_index(pair.robot),
        task_id=list_tasks().index(pair.task),
        instruction_id=instruction_index(pair.task),
        episode_index=episode_index,
        seed=episode.seed,
        num_entities=len(load_pair_spec(pair.robot, pair.task).entities),
    )
