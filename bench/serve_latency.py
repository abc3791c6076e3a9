"""Round-trip latency of ``motif-rl serve`` per action chunk on loopback, next to the in-process
chunk time of the same actor on the same observations.

The actor is the ``cpu`` preset's MOTIF chain (context encoders -> predictor -> codebook -> flow
policy, 4 Euler steps) for panda with random weights (latency does not depend on them; the adaLN
weights are perturbed so the blocks are not the identity); nothing is trained. Timed, call by
call interleaved so that other jobs on the machine hit every row alike (medians of wall time):

    in-process chunk      ServedPolicy.act_tensordict on a prepared batch-1 TensorDict: the
                          actor alone, as ``motif-rl eval`` calls it at a re-plan
    in-process + checks   ServedPolicy.act on the wire dict: + key/shape/NaN checks, TensorDict
    loopback round trip   PolicyClient.act -> PolicyServer (a thread of this process) on
                          tcp://127.0.0.1: + msgpack encode/decode both ways, ZeroMQ
    round trip + images   the same with two 224x224 RGB images in the message (a vision
                          policy's payload; this state policy ignores them)

    .venv/bin/python bench/serve_latency.py [--threads 1] [--repeats 50]

Ends with ``RESULT serve_roundtrip_ms=<loopback round trip>``, ``RESULT
serve_inprocess_chunk_ms=<in-process chunk>`` and ``RESULT serve_overhead_ms=<their
difference>``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch

from motif_rl import keys

ROBOT = "panda"


def cpu_preset_actor():
    """The cpu preset's chunked MOTIF actor for panda, random weights (as ``load_actor`` builds
    it)."""
    from motif_rl.config import TokenizerModelConfig, load_recipe
    from motif_rl.config.predictor import EncoderConfig, PerceiverConfig
    from motif_rl.data.buffer import padded_dims
    from motif_rl.data.normalization import NormalizationStats
    from motif_rl.embodiment import list_embodiments
    from motif_rl.encoders import build_context_encoder
    from motif_rl.envs.spec import MAX_TASK_ENTITIES
    from motif_rl.policy.actor import make_actor
    from motif_rl.policy.conditioning import Conditioning
    from motif_rl.policy.flow import FlowMatching
    from motif_rl.policy.model import MotifFlowPolicy, PolicyShapes
    from motif_rl.predictor.model import MotifPredictor
    from motif_rl.tokenizer.model import MotifTokenizer

    cfg = load_recipe("cpu")
    tok_cfg = TokenizerModelConfig(
        d_model=64,
        latent_dim=64,
        encoder_layers=2,
        decoder_layers=2,
        num_heads=4,
        discriminator_hidden=64,
        dropout=0.0,
    )
    enc = EncoderConfig(
        state=True, vision="none", language="fixed", fixed_dim=32, context_dim=64, state_hidden=64
    )
    tok = MotifTokenizer(tok_cfg, 32)
    ctx = build_context_encoder(enc)
    cond = Conditioning(
        ctx,
        MotifPredictor(
            PerceiverConfig(dim=64, depth=2, heads=4, dim_head=16),
            enc.context_dim,
            tok_cfg.latent_dim,
        ),
        tok,
    )
    p_max, a_max = padded_dims()
    m, d_e = cond.motif_shape
    robots = list_embodiments()
    shapes = PolicyShapes(robots, 16, a_max, p_max, cond.context_dim, d_e, m, MAX_TASK_ENTITIES)
    pcfg = cfg.policy
    policy = MotifFlowPolicy(pcfg.model, shapes, pcfg.flow.num_buckets)
    with torch.no_grad():
        for name, p in policy.named_parameters():
            if ".ada" in name:
                p.normal_(0.0, 0.02)
    R = len(robots)
    stats = NormalizationStats(
        robots,
        -torch.ones(R, p_max),
        torch.ones(R, p_max),
        -torch.ones(R, a_max),
        torch.ones(R, a_max),
    )
    actor = make_actor(
        policy,
        FlowMatching.from_config(pcfg.flow),
        cond,
        stats,
        ROBOT,
        pcfg.motif,
        pcfg.actor.n_action_steps,
    )
    return actor, sum(p.numel() for p in policy.parameters()) / 1e6


def observations(fields, n: int, seed: int = 0) -> list[dict]:
    """``n`` different well-formed wire observations of panda."""
    from motif_rl.serve.observation import example_observation

    g = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        obs = example_observation(ROBOT, fields)
        obs[keys.PROPRIO] = (g.standard_normal(obs[keys.PROPRIO].shape) * 0.3).astype(np.float32)
        obs[keys.TASK_STATE] = (g.standard_normal((3, 7)) * 0.1).astype(np.float32)
        obs[keys.TASK_STATE_MASK] = np.array([True, True, False])
        obs[keys.TCP_POSE][:3] = g.uniform(-0.2, 0.4, 3)
        out.append(obs)
    return out


def time_interleaved(fns: dict, repeats: int, warmup: int = 3) -> dict[str, float]:
    """name -> median wall ms; the candidates alternate call by call."""
    for fn in fns.values():
        for _ in range(warmup):
            fn()
    wall: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            wall[name].append((time.perf_counter() - t0) * 1e3)
    return {k: statistics.median(v) for k, v in wall.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    ap.add_argument("--repeats", type=int, default=50)
    args = ap.parse_args()
    from motif_rl.serve import PolicyClient, PolicyServer
    from motif_rl.serve.codec import encode
    from motif_rl.serve.policy import serve_actor

    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    actor, params = cpu_preset_actor()
    served = serve_actor(actor, ROBOT, {"policy": "cpu preset, random weights"})
    obs = observations(served.fields, 8)
    tds = [served.to_tensordict(served.check(o)) for o in obs]
    images = {k: np.zeros((224, 224, 3), np.uint8) for k in (keys.RGB_BASE, keys.RGB_WRIST)}
    with_images = [{**o, **images} for o in obs]
    i = {"n": 0}

    def nxt() -> int:
        i["n"] = (i["n"] + 1) % len(obs)
        return i["n"]

    with (
        PolicyServer(served, port=0, log=print) as server,
        PolicyClient(server.address, timeout_s=60) as client,
    ):
        np.testing.assert_allclose(client.act(obs[0]), served.act_tensordict(tds[0]), atol=1e-6)
        ms = time_interleaved(
            {
                "in-process chunk": lambda: served.act_tensordict(tds[nxt()]),
                "in-process + checks": lambda: served.act(obs[nxt()]),
                "loopback round trip": lambda: client.act(obs[nxt()]),
                "round trip + 2 RGB 224x224": lambda: client.act(with_images[nxt()]),
            },
            args.repeats,
        )
    sizes = {
        "state": len(encode({"cmd": "act", "obs": obs[0]})),
        "images": len(encode({"cmd": "act", "obs": with_images[0]})),
        "reply": len(
            encode({"action": served.act_tensordict(tds[0]), "n_action_steps": 8, "server_ms": 1.0})
        ),
    }
    chunk = ms["in-process chunk"]
    print(
        f"threads={args.threads}  robot={ROBOT}  chunk=({served.chunk_size}, {served.action_dim})  "
        f"policy params {params:.2f} M  repeats={args.repeats}"
    )
    print(
        f"message bytes: request {sizes['state']} (state), {sizes['images']} (+ images); "
        f"reply {sizes['reply']}"
    )
    print(f"{'what':32s} {'median ms':>10s} {'x in-process':>13s}")
    for name, v in ms.items():
        print(f"{name:32s} {v:10.2f} {v / chunk:13.2f}")
    rt = ms["loopback round trip"]
    print(f"RESULT serve_roundtrip_ms={rt:.2f}")
    print(f"RESULT serve_inprocess_chunk_ms={chunk:.2f}")
    print(f"RESULT serve_overhead_ms={rt - chunk:.2f}")


if __name__ == "__main__":
    main()
