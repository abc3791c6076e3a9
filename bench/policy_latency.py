"""CPU latency of the MOTIF actor (Stage III + the frozen Stage I/II chain) vs the DP baseline.

Times, at batch 1, one re-plan of the whole actor (PROPRIO normalisation -> context encoders ->
predictor -> codebook -> flow policy with 4 Euler steps -> de-normalisation) for the ``cpu``
and ``paper`` presets, the flow policy alone, and the Diffusion Policy baseline with 100-step
DDPM and 10-step DDIM; then the amortised cost per env step (one plan every n_action_steps=8
steps) against the step time of ``make_env("panda", "PushCube")`` (state obs, random actions).
Weights are random (latency does not depend on them). The paper preset's context uses the
state + fixed-instruction encoders at the paper's widths (no DINOv2/T5 on a CPU).

    .venv/bin/python bench/policy_latency.py [--threads 1] [--repeats 30] [--env-steps 200]

Ends with ``RESULT chunk_ms=<cpu preset, batch 1>`` (target <= 15) and
``RESULT policy_step_fraction=<amortised policy time / env step time>`` (target <= 0.25).
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from motif_rl import keys
from motif_rl.embodiment import get_embodiment, list_embodiments, robot_index


def _stats():
    from motif_rl.data.buffer import padded_dims
    from motif_rl.data.normalization import NormalizationStats

    p, a = padded_dims()
    R = len(list_embodiments())
    return NormalizationStats(list_embodiments(), -torch.ones(R, p), torch.ones(R, p), -torch.ones(R, a), torch.ones(R, a))


def _conditioning(preset: str):
    from motif_rl.config import TokenizerModelConfig
    from motif_rl.encoders import build_context_encoder
    from motif_rl.policy.conditioning import Conditioning
    from motif_rl.predictor.config import EncoderConfig, PerceiverConfig
    from motif_rl.predictor.model import MotifPredictor
    from motif_rl.tokenizer.model import MotifTokenizer

    if preset == "cpu":
        tok_cfg = TokenizerModelConfig(d_model=64, latent_dim=64, encoder_layers=2, decoder_layers=2, num_heads=4, discriminator_hidden=64, dropout=0.0)
        enc = EncoderConfig(state=True, vision="none", language="fixed", fixed_dim=32, context_dim=64, state_hidden=64)
        per = PerceiverConfig(dim=64, depth=2, heads=4, dim_head=16)
    else:
        tok_cfg = TokenizerModelConfig()
        enc = EncoderConfig(state=True, vision="none", language="fixed", fixed_dim=64, context_dim=512, state_hidden=128)
        per = PerceiverConfig()
    tok = MotifTokenizer(tok_cfg, 32)
    ctx = build_context_encoder(enc)
    return Conditioning(ctx, MotifPredictor(per, enc.context_dim, tok_cfg.latent_dim), tok)


def motif_actor(preset: str):
    from motif_rl.data.buffer import padded_dims
    from motif_rl.policy.actor import make_actor
    from motif_rl.policy.config import PRESETS
    from motif_rl.policy.flow import FlowMatching
    from motif_rl.policy.model import MotifFlowPolicy, PolicyShapes

    pcfg = PRESETS[preset]()
    cond = _conditioning(preset)
    p_max, a_max = padded_dims()
    m, d_e = cond.motif_shape
    shapes = PolicyShapes(list_embodiments(), 16, a_max, p_max, cond.context_dim, d_e, m)
    policy = MotifFlowPolicy(pcfg.model, shapes, pcfg.flow.num_buckets)
    return make_actor(policy, FlowMatching.from_config(pcfg.flow), cond, _stats(), "panda", "predicted", pcfg.actor.n_action_steps), policy


def dp_actor(sampler: str):
    from motif_rl.baselines.diffusion_policy import DiffusionPolicy, cpu_dp_config
    from motif_rl.baselines.train import DPSampler
    from motif_rl.data.buffer import padded_dims

    p_max, a_max = padded_dims()
    return DPSampler(DiffusionPolicy(cpu_dp_config(), 16, a_max, p_max, len(list_embodiments())).eval(), "panda", sampler)


def observation() -> TensorDict:
    spec = get_embodiment("panda")
    return TensorDict({
        keys.PROPRIO: torch.zeros(1, spec.proprio_dim), keys.TCP_POSE: torch.tensor([[0.3, 0, 0.2, 1, 0, 0, 0]]),
        keys.TASK_STATE: torch.zeros(1, 3, 7), keys.TASK_STATE_MASK: torch.tensor([[True, True, False]]),
        keys.ROBOT_ID: torch.full((1,), robot_index("panda")), keys.TASK_ID: torch.zeros(1, dtype=torch.long),
        keys.INSTRUCTION_ID: torch.zeros(1, dtype=torch.long), keys.IS_INIT: torch.ones(1, 1, dtype=torch.bool),
    }, batch_size=[1])


def time_ms(fn, repeats: int, warmup: int = 3) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times)


def env_step_ms(steps: int) -> float:
    from motif_rl.envs import make_env

    env = make_env("panda", "PushCube", seed=0)
    td = env.reset()
    for _ in range(10):
        td = env.rand_step(td)
    t0 = time.perf_counter()
    for _ in range(steps):
        td = env.rand_action(td)
        _, td = env.step_and_maybe_reset(td)
    ms = (time.perf_counter() - t0) * 1e3 / steps
    env.close()
    return ms


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=1, help="torch CPU threads (the target is stated for 2 cores)")
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--env-steps", type=int, default=200)
    args = ap.parse_args()
    from motif_rl.policy.flow import FlowMatching

    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    n_action_steps = 8
    rows: dict[str, float] = {}
    with torch.inference_mode(), set_exploration_type(ExplorationType.RANDOM):
        for preset in ("cpu", "paper"):
            actor, policy = motif_actor(preset)
            inner = actor.actor  # one re-plan: the whole chain
            rows[f"motif {preset}: actor chunk (chain + 4 Euler)"] = time_ms(lambda inner=inner: inner(observation()), args.repeats)
            td = inner(observation())
            flow = FlowMatching(steps=4)
            args_ = (td[keys.POLICY_PROPRIO], td[keys.ROBOT_ID], td[keys.MOTIF_Z_Q], td[keys.CONTEXT_TOKENS], td[keys.CONTEXT_MASK])
            rows[f"motif {preset}: flow policy only (4 Euler)"] = time_ms(lambda p=policy, a=args_, f=flow: p.sample(f, *a), args.repeats)
            rows[f"motif {preset}: params (M)"] = sum(p.numel() for p in policy.parameters()) / 1e6
        obs = observation()
        o = (torch.zeros(1, 24), obs[keys.ROBOT_ID], obs[keys.TCP_POSE], obs[keys.TASK_STATE], obs[keys.TASK_STATE_MASK])
        for sampler in ("ddpm", "ddim"):
            dp = dp_actor(sampler)
            rows[f"DP cpu: {sampler} ({'100' if sampler == 'ddpm' else '10'} steps)"] = time_ms(lambda dp=dp: dp(*o), max(5, args.repeats // 5 if sampler == "ddpm" else args.repeats))
    env_ms = env_step_ms(args.env_steps)
    chunk = rows["motif cpu: actor chunk (chain + 4 Euler)"]
    print(f"threads={args.threads}  batch=1  n_action_steps={n_action_steps}")
    print(f"{'what':48s} {'ms':>9s} {'x motif cpu chunk':>18s}")
    for name, v in rows.items():
        if name.endswith("(M)"):
            print(f"{name:48s} {v:9.2f}")
        else:
            print(f"{name:48s} {v:9.2f} {v / chunk:18.2f}")
    print(f"{'env step (panda PushCube, state)':48s} {env_ms:9.2f}")
    amortised = chunk / n_action_steps
    print(f"amortised motif cpu policy per env step: {amortised:.2f} ms = {amortised / env_ms:.3f} of an env step")
    for name in ("motif paper: actor chunk (chain + 4 Euler)", "DP cpu: ddpm (100 steps)", "DP cpu: ddim (10 steps)"):
        print(f"  {name}: {rows[name] / n_action_steps / env_ms:.3f} of an env step")
    print(f"RESULT chunk_ms={chunk:.2f}")
    print(f"RESULT policy_step_fraction={amortised / env_ms:.3f}")


if __name__ == "__main__":
    main()
