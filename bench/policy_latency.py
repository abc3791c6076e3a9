"""CPU latency of the MOTIF actor (Stage III + the frozen Stage I/II chain) vs the DP baseline.

Times, at batch 1, one re-plan of the whole actor (PROPRIO normalisation -> context encoders ->
predictor -> codebook -> flow policy with 4 Euler steps -> de-normalisation) for the ``cpu``
and ``paper`` presets, the flow policy alone, and the Diffusion Policy baseline with 100-step
DDPM and 10-step DDIM; then the amortised cost per env step, measured as one cycle of
n_action_steps=8 actor calls (1 plan + 7 steps from the chunk) / 8, against the step time of
``make_env("panda", "PushCube")`` (state obs, random actions). Every MOTIF row is timed twice,
interleaved call by call: the deployed path ("fast": ``MotifFlowPolicy.sample_fast``) and the
plain one ("plain": ``MotifFlowPolicy.sample``, the path before the fast one existed), so
before/after share the machine's load.
Medians of wall time, and of this thread's CPU time (``time.thread_time``: less sensitive to
other jobs on a shared machine). Weights are random (latency does not depend on them; the
adaLN weights are perturbed so the blocks are not the identity). The paper preset's context
uses the state + fixed-instruction encoders at the paper's widths (no DINOv2/T5 on a CPU).

    .venv/bin/python bench/policy_latency.py [--threads 1] [--repeats 30] [--env-steps 200]

A compute floor is measured too: every ``F.linear`` call of one fast chunk is recorded (its
input shape and the layer's weights) and replayed back to back, so ``gemm floor`` is the time
of the chunk's matrix multiplies alone, with no attention, normalisation, activation or Python.
Its per-env-step fraction is what any implementation of this model would still pay at batch 1
in fp32 with 8-step re-planning.

Ends with ``RESULT chunk_ms=<cpu preset, batch 1, fast>`` (target <= 15),
``RESULT policy_step_fraction=<amortised policy time / env step time, fast>`` (target <= 0.25)
and ``RESULT gemm_floor_step_fraction=<the chunk's GEMMs alone / 8 / env step time>``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch
import torch.nn.functional as F
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from motif_rl import keys
from motif_rl.embodiment import get_embodiment, list_embodiments, robot_index


def _stats():
    from motif_rl.data.buffer import padded_dims
    from motif_rl.data.normalization import NormalizationStats

    p, a = padded_dims()
    R = len(list_embodiments())
    return NormalizationStats(
        list_embodiments(), -torch.ones(R, p), torch.ones(R, p), -torch.ones(R, a), torch.ones(R, a)
    )


def _conditioning(preset: str):
    """The preset's Stage I tokenizer, Stage II encoders and predictor, random weights (their
    sizes come from the recipe, so the timing follows the preset)."""
    from dataclasses import replace

    from motif_rl.config import load_recipe
    from motif_rl.encoders import build_context_encoder
    from motif_rl.policy.conditioning import Conditioning
    from motif_rl.predictor.model import MotifPredictor
    from motif_rl.tokenizer.model import MotifTokenizer

    recipe = load_recipe(preset)
    tok_cfg = replace(recipe.tokenizer.model, num_embodiments=len(list_embodiments()))
    # state + fixed language embeddings (no image encoder: the policy's cost is what is timed)
    enc = replace(recipe.predictor.encoders, state=True, vision="none", language="fixed")
    tok = MotifTokenizer(tok_cfg, recipe.data.window_size)
    ctx = build_context_encoder(enc)
    return Conditioning(
        ctx, MotifPredictor(recipe.predictor.model, enc.context_dim, tok_cfg.latent_dim), tok
    )


def motif_actor(preset: str, chunk_noise: str = "fixed"):
    from motif_rl.config import load_recipe
    from motif_rl.data.buffer import padded_dims
    from motif_rl.envs.spec import MAX_TASK_ENTITIES
    from motif_rl.policy.actor import make_actor
    from motif_rl.policy.flow import FlowMatching
    from motif_rl.policy.model import MotifFlowPolicy, PolicyShapes

    pcfg = load_recipe(preset).policy
    cond = _conditioning(preset)
    p_max, a_max = padded_dims()
    m, d_e = cond.motif_shape
    own_state = "state" in pcfg.model.context_parts
    shapes = PolicyShapes(
        list_embodiments(),
        16,
        a_max,
        p_max,
        cond.context_dim,
        d_e,
        m,
        task_entities=MAX_TASK_ENTITIES if own_state else 0,
    )
    policy = MotifFlowPolicy(pcfg.model, shapes, pcfg.flow.num_buckets)
    with torch.no_grad():  # adaLN-Zero starts as the identity; give the blocks something to do
        for name, p in policy.named_parameters():
            if ".ada" in name:
                p.normal_(0.0, 0.02)
    return make_actor(
        policy,
        FlowMatching.from_config(pcfg.flow),
        cond,
        _stats(),
        "panda",
        "predicted",
        pcfg.actor.n_action_steps,
        chunk_noise=chunk_noise,
    ), policy


def dp_actor(sampler: str):
    from dataclasses import replace

    from motif_rl.baselines.actor import DPSampler
    from motif_rl.baselines.diffusion_policy import DiffusionPolicy
    from motif_rl.config import load_recipe_sections
    from motif_rl.data.buffer import padded_dims

    p_max, a_max = padded_dims()
    dcfg = replace(load_recipe_sections("cpu")[1], arch="transformer")  # the transformer DP
    return DPSampler(
        DiffusionPolicy(dcfg, 16, a_max, p_max, len(list_embodiments())).eval(),
        "panda",
        sampler,
    )


def observation() -> TensorDict:
    spec = get_embodiment("panda")
    return TensorDict(
        {
            keys.PROPRIO: torch.zeros(1, spec.proprio_dim),
            keys.TCP_POSE: torch.tensor([[0.3, 0, 0.2, 1, 0, 0, 0]]),
            keys.TASK_STATE: torch.zeros(1, 3, 7),
            keys.TASK_STATE_MASK: torch.tensor([[True, True, False]]),
            keys.ROBOT_ID: torch.full((1,), robot_index("panda")),
            keys.TASK_ID: torch.zeros(1, dtype=torch.long),
            keys.INSTRUCTION_ID: torch.zeros(1, dtype=torch.long),
            keys.IS_INIT: torch.ones(1, 1, dtype=torch.bool),
        },
        batch_size=[1],
    )


def time_interleaved(fns: dict, repeats: int, warmup: int = 3) -> dict[str, tuple[float, float]]:
    """name -> (median wall ms, median thread-CPU ms); the candidates alternate call by call."""
    for fn in fns.values():
        for _ in range(warmup):
            fn()
    wall: dict[str, list[float]] = {k: [] for k in fns}
    cpu: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            t0, c0 = time.perf_counter(), time.thread_time()
            fn()
            wall[name].append((time.perf_counter() - t0) * 1e3)
            cpu[name].append((time.thread_time() - c0) * 1e3)
    return {k: (statistics.median(wall[k]), statistics.median(cpu[k])) for k in fns}


def set_plain(actor, plain: bool) -> None:
    """Switch the flow sampler between ``sample_fast`` (deployed) and the plain ``sample``."""
    actor.actor.module[
        2
    ].module.fast = not plain  # ProprioInput, conditioning, FlowSampler, ActionOutput


def chunk_fn(actor, plain: bool):
    """One re-plan of the whole chain (a fresh observation)."""

    def run():
        set_plain(actor, plain)
        actor.actor(observation())

    return run


def cycle_fn(actor, plain: bool, steps: int):
    """One plan + ``steps - 1`` steps from the chunk (MultiStepActorWrapper), as an env sees them
    between two plans."""
    td = observation()

    def run():
        set_plain(actor, plain)
        td[keys.IS_INIT] = torch.ones(1, 1, dtype=torch.bool)
        actor(td)
        td[keys.IS_INIT] = torch.zeros(1, 1, dtype=torch.bool)
        for _ in range(steps - 1):
            actor(td)

    return run


class _RecordLinear(torch.overrides.TorchFunctionMode):
    """Records (input shape, weight, bias) of every ``F.linear`` called inside it."""

    def __init__(self):
        super().__init__()
        self.calls: list[tuple[torch.Size, torch.Tensor, torch.Tensor | None]] = []

    def __torch_function__(self, func, types, args=(), kwargs=None):
        kwargs = kwargs or {}
        if func is F.linear:
            x, w = args[0], args[1]
            b = args[2] if len(args) > 2 else kwargs.get("bias")
            self.calls.append((x.shape, w, b))
        return func(*args, **kwargs)


def gemm_floor_fn(actor):
    """The recorded ``F.linear`` calls of one re-plan, replayed back to back on fresh inputs."""
    rec = _RecordLinear()
    with rec:
        actor.actor(observation())
    calls = [(torch.randn(shape), w, b) for shape, w, b in rec.calls]

    def run():
        for x, w, b in calls:
            F.linear(x, w, b)

    return run, len(calls), sum(2 * x.numel() * w.shape[0] for x, w, _ in calls)


def env_step_ms(steps: int) -> tuple[float, float]:
    """(wall ms, thread-CPU ms) per ``step_and_maybe_reset`` of
    ``make_env("panda", "PushCube")``, random actions."""
    from motif_rl.envs import make_env

    env = make_env("panda", "PushCube", seed=0)
    td = env.reset()
    for _ in range(10):
        td = env.rand_step(td)
    t0, c0 = time.perf_counter(), time.thread_time()
    for _ in range(steps):
        td = env.rand_action(td)
        _, td = env.step_and_maybe_reset(td)
    wall, cpu = (time.perf_counter() - t0) * 1e3 / steps, (time.thread_time() - c0) * 1e3 / steps
    env.close()
    return wall, cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--threads",
        type=int,
        default=1,
        help="torch CPU threads (the target is stated for 2 cores)",
    )
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--env-steps", type=int, default=200)
    args = ap.parse_args()
    from motif_rl.policy.flow import FlowMatching

    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    n_action_steps = 8
    rows: dict[str, tuple[float, float]] = {}
    params: dict[str, float] = {}
    for preset in ("cpu", "paper"):
        actor, policy = motif_actor(
            preset
        )  # built as load_actor builds it (not under inference_mode)
        reps = args.repeats if preset == "cpu" else max(5, args.repeats // 4)
        with torch.inference_mode(), set_exploration_type(ExplorationType.RANDOM):
            for mode, v in time_interleaved(
                {m: chunk_fn(actor, m == "plain") for m in ("fast", "plain")}, reps
            ).items():
                rows[f"motif {preset}: actor chunk, {mode}"] = v
            set_plain(actor, False)
            td = actor.actor(observation())
            a = (
                td[keys.POLICY_PROPRIO],
                td[keys.ROBOT_ID],
                td[keys.MOTIF_Z_Q],
                td[keys.CONTEXT_TOKENS],
                td[keys.CONTEXT_MASK],
            )
            sample = {"fast": policy.sample_fast, "plain": policy.sample}
            flow = FlowMatching(steps=4)
            for mode, v in time_interleaved(
                {m: (lambda f=f, a=a, flow=flow: f(flow, *a)) for m, f in sample.items()}, reps
            ).items():
                rows[f"motif {preset}: flow policy only, {mode}"] = v
            if (
                preset == "cpu"
            ):  # bf16 autocast of the fast path (AMX/AVX512-BF16 CPUs run bf16 GEMMs natively)

                def bf16(a=a, flow=flow, policy=policy):
                    with torch.autocast("cpu", dtype=torch.bfloat16):
                        policy.sample_fast(flow, *a)

                rows["motif cpu: flow policy only, fast, bf16 autocast"] = time_interleaved(
                    {"x": bf16}, reps
                )["x"]
            if preset == "cpu":
                floor, n_gemm, flops = gemm_floor_fn(actor)
                rows[f"motif cpu: gemm floor ({n_gemm} F.linear, {flops / 1e6:.0f} MFLOP)"] = (
                    time_interleaved({"x": floor}, reps)["x"]
                )
                cycles = {
                    m: cycle_fn(actor, m == "plain", n_action_steps) for m in ("fast", "plain")
                }
                for mode, (wall, cpu) in time_interleaved(cycles, max(5, reps // 2)).items():
                    rows[f"motif cpu: {n_action_steps}-step cycle / {n_action_steps}, {mode}"] = (
                        wall / n_action_steps,
                        cpu / n_action_steps,
                    )
            set_plain(actor, False)
        params[preset] = sum(p.numel() for p in policy.parameters()) / 1e6
    with torch.inference_mode(), set_exploration_type(ExplorationType.RANDOM):
        obs = observation()
        o = (
            torch.zeros(1, 24),
            obs[keys.ROBOT_ID],
            obs[keys.TCP_POSE],
            obs[keys.TASK_STATE],
            obs[keys.TASK_STATE_MASK],
        )
        for sampler in ("ddpm", "ddim"):
            dp = dp_actor(sampler)
            rows[f"DP transformer: {sampler} ({'100' if sampler == 'ddpm' else '10'} steps)"] = (
                time_interleaved(
                    {"x": lambda dp=dp: dp(*o)},
                    max(5, args.repeats // 5 if sampler == "ddpm" else args.repeats),
                )["x"]
            )
    env_ms, env_cpu = env_step_ms(args.env_steps)
    chunk = rows["motif cpu: actor chunk, fast"][0]
    print(
        f"threads={args.threads}  batch=1  n_action_steps={n_action_steps}  params: cpu "
        f"{params['cpu']:.2f} M, paper {params['paper']:.2f} M"
    )
    print(f"{'what':48s} {'wall ms':>9s} {'cpu ms':>9s} {'x motif cpu chunk':>18s}")
    for name, (wall, cpu) in rows.items():
        print(f"{name:48s} {wall:9.2f} {cpu:9.2f} {wall / chunk:18.2f}")
    print(f"{'env step (panda PushCube, state)':48s} {env_ms:9.2f} {env_cpu:9.2f}")
    step = {
        m: rows[f"motif cpu: {n_action_steps}-step cycle / {n_action_steps}, {m}"]
        for m in ("fast", "plain")
    }
    for m in ("fast", "plain"):
        print(
            f"amortised motif cpu policy per env step, {m}: {step[m][0]:.2f} ms = "
            f"{step[m][0] / env_ms:.3f} of an env step (CPU time: {step[m][1] / env_cpu:.3f})"
        )
    for name in (
        "motif paper: actor chunk, fast",
        "DP transformer: ddpm (100 steps)",
        "DP transformer: ddim (10 steps)",
    ):
        print(
            f"  {name}: {rows[name][0] / n_action_steps / env_ms:.3f} of an env step "
            f"(chunk / {n_action_steps})"
        )
    floor_ms = next(v for k, v in rows.items() if k.startswith("motif cpu: gemm floor"))[0]
    floor_fraction = floor_ms / n_action_steps / env_ms
    print(
        f"gemm floor per env step: {floor_ms / n_action_steps:.2f} ms = {floor_fraction:.3f} of an "
        "env step (the chunk's GEMMs alone, fp32, batch 1)"
    )
    print(
        "speed-up fast vs plain (wall): chunk "
        f"{rows['motif cpu: actor chunk, plain'][0] / chunk:.2f}x, per env step "
        f"{step['plain'][0] / step['fast'][0]:.2f}x"
    )
    print(f"RESULT chunk_ms={chunk:.2f}")
    print(f"RESULT policy_step_fraction={step['fast'][0] / env_ms:.3f}")
    print(f"RESULT gemm_floor_step_fraction={floor_fraction:.3f}")


if __name__ == "__main__":
    main()
