"""motif-rl serve: a server and a client on a free loopback port, with a tiny real checkpoint."""

import json

import numpy as np
import pytest
import torch
import zmq
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from motif_rl import keys
from motif_rl.embodiment import get_embodiment, robot_index
from motif_rl.serve import PolicyClient, PolicyServer, ServerError, ServerTimeout
from motif_rl.serve.codec import decode, encode
from motif_rl.serve.observation import instruction_ids
from motif_rl.serve.policy import NotServableError, load_served_policy


def observation(robot="panda", seed=0) -> dict:
    """One wire observation (no batch dim) with the env's keys."""
    g = np.random.default_rng(seed)
    spec = get_embodiment(robot)
    return {
        "robot": robot,
        keys.PROPRIO: (g.standard_normal(spec.proprio_dim) * 0.1).astype(np.float32),
        keys.TCP_POSE: np.array([0.3, 0.0, 0.2, 1, 0, 0, 0], np.float32),
        keys.TASK_STATE: g.standard_normal((3, 7)).astype(np.float32),
        keys.TASK_STATE_MASK: np.array([True, True, False]),
        keys.INSTRUCTION_ID: 0,
    }


def as_env_tensordict(obs: dict, robot="panda") -> TensorDict:
    """The same observation as the env's batch-1 TensorDict (what `motif-rl eval` feeds)."""
    data = {k: torch.as_tensor(v)[None] for k, v in obs.items() if k != "robot"}
    data[keys.ROBOT_ID] = torch.full((1,), robot_index(robot))
    data[keys.IS_INIT] = torch.ones(1, 1, dtype=torch.bool)
    return TensorDict(data, batch_size=[1])


@pytest.fixture(scope="module")
def served(policy_ckpt):
    return load_served_policy(str(policy_ckpt), "panda")


@pytest.fixture
def client(served):
    with (
        PolicyServer(served, port=0, log=lambda msg: None) as server,
        PolicyClient(server.address, timeout_s=30) as c,
    ):
        yield c


def test_the_served_chunk_is_the_in_process_actors(policy_ckpt, client):
    from motif_rl.policy.actor import load_actor

    actor = load_actor(policy_ckpt, "panda")  # how `motif-rl eval` builds it
    for seed in range(3):
        obs = observation(seed=seed)
        with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
            want = actor(as_env_tensordict(obs))[keys.POLICY_ACTION_CHUNK][0].numpy()
        got = client.act(obs)
        assert got.shape == (16, 8) and got.dtype == np.float32
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-6)
        # the first n_action_steps rows are the actions eval would execute
        with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
            np.testing.assert_allclose(
                actor(as_env_tensordict(obs))[keys.ACTION][0].numpy(), got[0], atol=1e-6
            )


def test_info_describes_robot_chunk_and_observation(client, policy_ckpt):
    from motif_rl.checkpoint import load_checkpoint
    from motif_rl.config import load_recipe

    info = client.info()
    trained = load_checkpoint(policy_ckpt).config["policy"]["actor"]["n_action_steps"]
    assert trained == load_recipe("cpu").policy.actor.n_action_steps  # what the fixture trains
    assert info["robot"] == "panda" and info["stage"] == "policy"
    assert (info["chunk_size"], info["action_dim"], info["n_action_steps"]) == (16, 8, trained)
    assert info["observation"][keys.PROPRIO]["shape"] == [18]
    assert info["observation"][keys.TASK_STATE] == {
        "dtype": "float32",
        "shape": [3, 7],
        "help": info["observation"][keys.TASK_STATE]["help"],
    }
    assert keys.ROBOT_ID not in info["observation"]
    json.dumps(info)  # plain data


def test_the_instruction_may_be_sent_as_text(client):
    text = {i: t for t, i in instruction_ids().items()}[0]
    by_id = client.act(observation())
    by_text = {**observation(), "instruction": text}
    del by_text[keys.INSTRUCTION_ID]
    np.testing.assert_array_equal(client.act(by_text), by_id)


def _without(obs, key):
    return {k: v for k, v in obs.items() if k != key}


BAD = {
    "missing key": (_without(observation(), keys.TASK_STATE), "lacks 'task_state'"),
    "misspelt key": (
        {**_without(observation(), keys.PROPRIO), "propio": np.zeros(18, np.float32)},
        "did you mean 'proprio'",
    ),
    "wrong shape": (
        {**observation(), keys.PROPRIO: np.zeros(16, np.float32)},
        r"shape \(16,\) but panda's policy needs proprio \(18,\)",
    ),
    "batched": (
        {**observation(), keys.TCP_POSE: np.zeros((1, 7), np.float32)},
        "no batch dim",
    ),
    "another robot": (observation("xarm6"), "serves 'panda' but the observation is from 'xarm6'"),
    "no robot": (_without(observation(), "robot"), "has no 'robot' entry"),
    "NaN": (
        {**observation(), keys.TCP_POSE: np.array([np.nan, 0, 0, 1, 0, 0, 0], np.float32)},
        "'tcp_pose' holds 1 NaN/inf",
    ),
    "bad mask": ({**observation(), keys.TASK_STATE_MASK: np.array([2, 0, 0])}, "bool"),
    "unknown instruction": (
        {**_without(observation(), keys.INSTRUCTION_ID), "instruction": "dance"},
        "unknown instruction 'dance'",
    ),
    "not a map": ("proprio", "must be a map"),
}


def test_each_bad_observation_gets_an_error_and_the_next_request_works(client):
    good = client.act(observation())
    for name, (obs, match) in BAD.items():
        with pytest.raises(ServerError, match=match):
            client.request({"cmd": "act", "obs": obs})
        np.testing.assert_array_equal(client.act(observation()), good), name


def test_malformed_messages_get_an_error_reply(served):
    with PolicyServer(served, port=0, log=lambda msg: None) as server:
        ctx = zmq.Context()
        sock = ctx.socket(zmq.REQ)
        sock.setsockopt(zmq.RCVTIMEO, 30000)
        sock.setsockopt(zmq.LINGER, 0)
        sock.connect(server.address)
        try:
            for raw, match in [
                (b"\xc1 not msgpack", "not valid msgpack"),
                (encode({"cmd": "fly"}), "unknown request 'fly'"),
                (encode({"cmd": "act"}), "needs 'obs'"),
                (encode([1, 2]), "unknown request 'list'"),
            ]:
                sock.send(raw)
                reply = decode(sock.recv())
                assert set(reply) == {"error", "type"} and match in reply["error"], reply
            sock.send(encode({"cmd": "act", "obs": observation()}))
            assert decode(sock.recv())["action"].shape == (16, 8)
        finally:
            sock.close()
            ctx.term()
        assert server.errors == 4 and server.requests == 5


def test_default_bind_is_loopback_and_other_hosts_are_announced(served):
    from motif_rl.cli import build_parser

    assert PolicyServer(served).host == "127.0.0.1"
    args = build_parser().parse_args(["serve", "--policy", "hold", "--robot", "panda"])
    assert (args.host, args.port) == ("127.0.0.1", 5555)
    server = PolicyServer(served, port=0).start()
    try:
        endpoint = server._sock.getsockopt(zmq.LAST_ENDPOINT).decode()
        assert endpoint.startswith("tcp://127.0.0.1:")
    finally:
        server.close()
    said = []
    server = PolicyServer(served, host="0.0.0.0", port=0, log=said.append).start()
    server.close()
    assert said and "WARNING: binding to 0.0.0.0, not loopback" in said[0]


def test_a_client_without_a_server_times_out_clearly():
    with PolicyClient("tcp://127.0.0.1:1", timeout_s=0.2) as c:
        with pytest.raises(ServerTimeout, match=r"no reply from tcp://127.0.0.1:1 within 0.2 s"):
            c.info()
        with pytest.raises(ServerTimeout):  # the rebuilt socket can send again
            c.info()


def test_hold_is_served_as_one_step_chunks():
    served = load_served_policy("hold", "xarm6")
    obs = observation("xarm6")
    chunk = served.act(obs)
    spec = get_embodiment("xarm6")
    assert chunk.shape == (1, spec.action_dim) and served.n_action_steps == 1
    np.testing.assert_allclose(chunk[0, :-1], obs[keys.PROPRIO][: spec.num_arm_joints])
    assert chunk[0, -1] == spec.gripper_open
    assert list(served.fields) == [keys.PROPRIO]


def test_stateful_and_simulator_bound_policies_are_not_served(tmp_path):
    from motif_rl.checkpoint import MODEL_FILE

    for stage, match in [
        ("residual", "serve its base policy"),
        ("gt_motif_oracle", "replays the simulator's expert"),
        ("tokenizer", "not a policy"),
    ]:
        ckpt = tmp_path / stage
        ckpt.mkdir()
        (ckpt / MODEL_FILE).write_bytes(b"")
        (ckpt / "manifest.json").write_text(json.dumps({"stage": stage}))
        with pytest.raises(NotServableError, match=match):
            load_served_policy(str(ckpt), "panda")
    with pytest.raises(NotServableError, match="needs an env's action spec"):
        load_served_policy("random", "panda")


def test_a_data_only_robot_is_served_and_its_check_says_there_is_no_simulator():
    from motif_rl.embodiment.data_only import data_only_embodiment
    from motif_rl.embodiment.registry import register_embodiment
    from motif_rl.serve.check import run_check

    register_embodiment(
        data_only_embodiment(
            "arm_on_desk",
            action_dim=7,
            num_joints=8,
            workspace_low=(-0.5, -0.5, 0.0),
            workspace_high=(0.5, 0.5, 0.6),
        )
    )
    served = load_served_policy("hold", "arm_on_desk")
    result = run_check(served, "PushCube", timeout_s=30)
    assert result.task is None and len(result.latencies_ms) == 5
    assert "data-only robot" in result.summary() and "no simulator" in result.summary()
