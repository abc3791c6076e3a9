"""The gt-motif oracle: reference windows laid out like training windows, step counting, the
real expert."""

import pytest
import torch
from tensordict import TensorDict

from motif_rl import keys
from motif_rl.canonical import KTCTransform
from motif_rl.embodiment import robot_index
from motif_rl.envs.spec import list_tasks
from motif_rl.policy.oracle import OracleReferenceWindow, ReferenceTrajectory


def _trajectory(T: int, seed: int = 0) -> ReferenceTrajectory:
    g = torch.Generator().manual_seed(seed)
    pos = torch.cumsum(torch.rand(T + 1, 3, generator=g) * 0.01, 0)
    quat = torch.nn.functional.normalize(
        torch.tensor([1.0, 0.0, 0.0, 0.0]) + 0.05 * torch.randn(T + 1, 4, generator=g), dim=-1
    )
    return ReferenceTrajectory.from_poses(torch.cat([pos, quat], -1), success=True)


def test_window_layout_matches_training_windows():
    ref = _trajectory(T=10)
    poses, progress, mask = ref.window(0, 4)
    assert (
        torch.equal(poses, ref.poses[:4])
        and mask.all()
        and torch.allclose(progress, torch.arange(4) / 10)
    )
    poses, progress, mask = ref.window(8, 4)  # rows 8, 9, 10, then padding with row 10
    assert torch.equal(poses, ref.poses[[8, 9, 10, 10]]) and mask.tolist() == [
        True,
        True,
        True,
        False,
    ]
    assert progress.tolist() == pytest.approx([0.8, 0.9, 1.0, 1.0])
    late, _, mask = ref.window(
        25, 4
    )  # past the expert's end: its last motion (start T-1), as no training window starts on T
    assert torch.equal(late, ref.poses[[9, 10, 10, 10]]) and mask.tolist() == [
        True,
        True,
        False,
        False,
    ]


def test_reference_window_counts_steps_and_restarts_on_is_init():
    refs, calls = {1: _trajectory(40, 1), 2: _trajectory(40, 2)}, []

    def reference(task, seed):
        calls.append((task, seed))
        return refs[seed]

    module = OracleReferenceWindow("panda", window=32, ktc=True, reference=reference)
    ktc = KTCTransform(enabled=True)

    def step(seed, init):
        td = TensorDict(
            {
                keys.EPISODE_SEED: torch.tensor([seed]),
                keys.TASK_ID: torch.tensor([list_tasks().index("PushCube")]),
                keys.ROBOT_ID: torch.tensor([robot_index("panda")]),
                keys.IS_INIT: torch.tensor([[init]]),
            },
            batch_size=[1],
        )
        return module(td)

    out = [step(1, True)] + [step(1, False) for _ in range(3)]
    rid = torch.tensor([robot_index("panda")])
    for t, td in enumerate(out):
        poses, progress, mask = refs[1].window(t, 32)
        assert torch.allclose(
            td[keys.POSE_WINDOW], ktc.canonicalize(poses[None], rid)
        )  # KTC exactly as in training
        assert torch.equal(td[keys.WINDOW_MASK][0], mask) and torch.allclose(
            td[keys.WINDOW_PROGRESS][0], progress
        )
    assert out[0][keys.POSE_WINDOW].shape == (1, 32, 9) and calls == [("PushCube", 1)]
    again = step(2, True)  # a new episode: back to step 0 of the new seed's reference
    assert calls[-1] == ("PushCube", 2)
    assert torch.allclose(
        again[keys.POSE_WINDOW], ktc.canonicalize(refs[2].window(0, 32)[0][None], rid)
    )


@pytest.mark.sim
def test_expert_reference_starts_where_the_evaluated_episode_starts():
    from motif_rl.envs import make_env
    from motif_rl.policy.oracle import ExpertReference
    from motif_rl.seeds import eval_seed

    seed = eval_seed(0, 0)
    reference = ExpertReference("panda")
    ref = reference("PushCube", seed)
    reference.close()
    env = make_env("panda", "PushCube", episode_seeds=[seed])
    first = env.reset()
    env.close()
    assert ref.success and ref.poses.shape[0] > 10 and ref.progress[-1] == 1.0
    assert torch.allclose(
        ref.poses[0], first[keys.TCP_POSE][0], atol=1e-5
    )  # same initial state as the eval env
    assert (ref.poses[-1, :3] - ref.poses[0, :3]).norm() > 0.02  # the expert moved the gripper
