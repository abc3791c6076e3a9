"""The deployed actor: chunk execution, re-planning, determinism, checkpoint round trip, bad
input."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from motif_rl import keys
from motif_rl.checkpoint import CheckpointError, load_checkpoint
from motif_rl.config import load_recipe
from motif_rl.embodiment import get_embodiment, robot_index
from motif_rl.policy.actor import load_actor
from motif_rl.policy.modules import NonFiniteActionError
from motif_rl.policy.projectors import UnknownRobotError
from motif_rl.train.policy import train_policy

from .conftest import H_A, flow_sampler, tiny_conditioning
from .test_train import TINY


@pytest.fixture(scope="module")
def policy_ckpt(tmp_path_factory, synthetic_sources):
    cfg = load_recipe("cpu", TINY + ["policy.train.max_steps=2"])
    pcfg = cfg.policy
    return train_policy(
        cfg,
        pcfg,
        tiny_conditioning(),
        tmp_path_factory.mktemp("policy"),
        sources=synthetic_sources,
        progress=False,
    )


def obs(robot="panda", B=2, seed=0) -> TensorDict:
    """An observation TensorDict shaped like the env's (raw, robot-specific proprio)."""
    g = torch.Generator().manual_seed(seed)
    spec = get_embodiment(robot)
    return TensorDict(
        {
            keys.PROPRIO: torch.randn(B, spec.proprio_dim, generator=g) * 0.1,
            keys.TCP_POSE: torch.cat(
                [torch.rand(B, 3, generator=g), torch.tensor([[1.0, 0, 0, 0]]).expand(B, 4)], -1
            ),
            keys.TASK_STATE: torch.randn(B, 3, 7, generator=g),
            keys.TASK_STATE_MASK: torch.tensor([[True, True, False]]).expand(B, 3),
            keys.ROBOT_ID: torch.full((B,), robot_index(robot)),
            keys.TASK_ID: torch.zeros(B, dtype=torch.long),
            keys.INSTRUCTION_ID: torch.zeros(B, dtype=torch.long),
            keys.IS_INIT: torch.ones(B, 1, dtype=torch.bool),
        },
        batch_size=[B],
    )


def test_chunk_execution_and_replanning(policy_ckpt):
    actor = load_actor(policy_ckpt, "panda", conditioning=tiny_conditioning(), n_action_steps=8)
    td = obs()
    seen = []
    with set_exploration_type(ExplorationType.RANDOM):
        for step in range(20):
            td[keys.IS_INIT] = torch.tensor(
                [[step == 0], [step in (0, 5)]]
            )  # env 1 resets at step 5
            actor(td)
            chunk = td[keys.POLICY_ACTION_CHUNK].clone()
            assert chunk.shape == (2, H_A, 8) and td[keys.ACTION].shape == (2, 8)
            counter = td["counter"].reshape(-1)
            for b in range(2):  # the action is the chunk entry the counter points at
                torch.testing.assert_close(td[keys.ACTION][b], chunk[b, counter[b] - 1])
            seen.append((counter.tolist(), chunk))
    # env 0: plans at 0, 8, 16; env 1: at 0, 5 (reset), 13 (8 later)
    assert [c[0] for c, _ in seen] == [1, 2, 3, 4, 5, 6, 7, 8, 1, 2, 3, 4, 5, 6, 7, 8, 1, 2, 3, 4]
    assert [c[1] for c, _ in seen] == [1, 2, 3, 4, 5, 1, 2, 3, 4, 5, 6, 7, 8, 1, 2, 3, 4, 5, 6, 7]
    for s in range(1, 20):
        same0 = torch.equal(seen[s][1][0], seen[s - 1][1][0])
        same1 = torch.equal(seen[s][1][1], seen[s - 1][1][1])
        assert same0 == (s not in (8, 16)), s
        assert same1 == (s not in (5, 13)), s


def test_deterministic_mode_repeats_random_mode_does_not(policy_ckpt):
    actor = load_actor(policy_ckpt, "xarm6", conditioning=tiny_conditioning())
    chunks = {}
    for mode in (ExplorationType.DETERMINISTIC, ExplorationType.RANDOM):
        with set_exploration_type(mode):
            chunks[mode] = [actor(obs("xarm6", B=1))[keys.POLICY_ACTION_CHUNK] for _ in range(2)]
    torch.testing.assert_close(
        chunks[ExplorationType.DETERMINISTIC][0], chunks[ExplorationType.DETERMINISTIC][1]
    )
    assert not torch.allclose(chunks[ExplorationType.RANDOM][0], chunks[ExplorationType.RANDOM][1])
    assert chunks[ExplorationType.RANDOM][0].shape == (1, H_A, 7)  # xarm6's own 7-D actions


def test_checkpoint_round_trip(policy_ckpt):
    actor = load_actor(policy_ckpt, "panda", conditioning=tiny_conditioning())
    saved = load_checkpoint(policy_ckpt).submodule_state("policy")
    policy = flow_sampler(actor).policy
    own = policy.state_dict()
    assert saved.keys() == own.keys() and all(torch.equal(saved[k], own[k]) for k in own)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        a = actor(obs())[keys.POLICY_ACTION_CHUNK]
        b = load_actor(policy_ckpt, "panda", conditioning=tiny_conditioning())(obs())[
            keys.POLICY_ACTION_CHUNK
        ]
    torch.testing.assert_close(a, b)
    # actions are de-normalised into the robot's units: within the data's min/max (up to
    # extrapolation), not [-1, 1]
    assert torch.isfinite(a).all()


def test_bad_input(policy_ckpt):
    with pytest.raises(UnknownRobotError, match="knows panda, xarm6, widowxai"):
        load_actor(policy_ckpt, "ur5", conditioning=tiny_conditioning())

    class FakeEnv:
        action_spec = torch.zeros(1, 7)

    with pytest.raises(ValueError, match=r"7-D but panda's action space .* is 8-D"):
        load_actor(policy_ckpt, "panda", conditioning=tiny_conditioning(), env=FakeEnv())
    with pytest.raises(CheckpointError, match="another Stage I tokenizer"):
        load_actor(policy_ckpt, "panda", conditioning=tiny_conditioning(seed=5))
    actor = load_actor(policy_ckpt, "panda", conditioning=tiny_conditioning())
    with pytest.raises(ValueError, match="loaded for robot panda"):
        actor(obs("panda").update({keys.ROBOT_ID: torch.full((2,), robot_index("xarm6"))}))
    with pytest.raises(ValueError, match="18-D proprio"):
        actor(obs("xarm6").update({keys.ROBOT_ID: torch.full((2,), robot_index("panda"))}))
    with pytest.raises(KeyError, match="InitTracker"):
        actor(obs().exclude(keys.IS_INIT))
    with torch.no_grad():
        flow_sampler(actor).policy.projectors.action_decoders["panda"][-1].bias.fill_(float("nan"))
    with pytest.raises(NonFiniteActionError, match="non-finite actions"):
        actor(obs())


def test_tokenizer_checkpoint_is_not_a_policy(tmp_path):
    from motif_rl.checkpoint import save_checkpoint

    save_checkpoint(
        tmp_path / "c",
        config={},
        model_state={"x": torch.zeros(1)},
        normalization={},
        manifest={"stage": "tokenizer"},
    )
    with pytest.raises(CheckpointError, match="not a Stage III policy checkpoint"):
        load_actor(tmp_path / "c", "panda")


def _reordered_copy(src, dst, order):
    """``src`` as if trained in a process whose robot table was ``order`` (rows permuted)."""
    import json
    import shutil

    from safetensors.torch import load_file, save_file

    from motif_rl.checkpoint import MANIFEST_FILE, NORMALIZATION_FILE

    ck = load_checkpoint(src)
    shutil.copytree(ck.path, dst)
    manifest = json.loads((dst / MANIFEST_FILE).read_text())
    old = manifest["dataset"]["robots"]
    rows = [old.index(n) for n in order if n in old]
    norm = load_file(str(dst / NORMALIZATION_FILE))
    norm = {
        k: (v[rows].contiguous() if k.startswith("normalization.") else v) for k, v in norm.items()
    }
    save_file(norm, str(dst / NORMALIZATION_FILE))
    manifest["dataset"]["robots"] = [n for n in order if n in old]
    manifest["robot_table"] = list(order)
    (dst / MANIFEST_FILE).write_text(json.dumps(manifest))
    return dst


def test_checkpoint_trained_with_another_robot_order_maps_by_name(policy_ckpt, tmp_path):
    swapped = _reordered_copy(policy_ckpt, tmp_path / "swapped", ["widowxai", "panda", "xarm6"])
    for robot in ("panda", "widowxai"):
        chunks = []
        for ck in (policy_ckpt, swapped):
            actor = load_actor(ck, robot, conditioning=tiny_conditioning())
            with set_exploration_type(ExplorationType.DETERMINISTIC):
                chunks.append(actor(obs(robot))[keys.POLICY_ACTION_CHUNK])
        torch.testing.assert_close(chunks[0], chunks[1])  # the same robot's rows, by name


def test_checkpoint_naming_an_unregistered_robot_is_refused(policy_ckpt, tmp_path):
    ghost = _reordered_copy(
        policy_ckpt, tmp_path / "ghost", ["panda", "xarm6", "widowxai", "ghost"]
    )
    with pytest.raises(
        CheckpointError, match=r"robot\(s\) ghost, which are not registered.*plugin"
    ):
        load_actor(ghost, "panda", conditioning=tiny_conditioning())
