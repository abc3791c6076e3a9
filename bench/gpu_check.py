"""The GPU check's Python parts (``scripts/gpu_check.sh`` runs each under its own ``timeout``).

    python bench/gpu_check.py cuda                       # exit 0 + device name, or 3: no CUDA
    python bench/gpu_check.py env      [--num-envs 256] [--steps 200]
    python bench/gpu_check.py train    --amp on|off [--steps 60]
    python bench/gpu_check.py eval     --out DIR [--num-envs 50]
    python bench/gpu_check.py residual --out DIR [--num-envs 64] [--steps 6400]

Each part ends with ``RESULT name=value`` lines (units in the name; docs/scaling.md, "GPU
check", says what each one means):

- ``env``: ManiSkill ``physx_cuda`` through ``make_env(robot, task, num_envs=N)``, random
  actions, ``step_and_maybe_reset``; env steps of all N envs per second, raw ManiSkill and
  through the TorchRL wrapper.
- ``train``: the real Stage III loop (``train_policy``) at the ``paper`` preset's sizes (DiT
  16 x 512, Perceiver 6 x 512, Stage I 256-d / 16 tokens) on the synthetic dataset, with
  randomly initialised frozen Stage I/II modules (no checkpoint or download needed). The
  synthetic data has no images, so the Stage II context is the task-state encoder + a fixed
  instruction embedding (not DINOv2 + T5). Windows/s over the steps after the first
  ``--log-every`` (CUDA warm-up excluded), from the loop's own ``train/windows_per_s``.
- ``eval``: ``motif-rl eval --policy hold --num-envs N`` on one pair (N episodes at once).
- ``residual``: ``motif-rl residual --policy hold ... num_envs=N eval_num_envs=50`` (SAC).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROBOT, TASK = "panda", "PushCube"
NO_CUDA_EXIT = 3


def cmd_cuda(_args) -> int:
    import torch

    if not torch.cuda.is_available():
        print(f"torch {torch.__version__}: torch.cuda.is_available() is False")
        return NO_CUDA_EXIT
    print(f"cuda: {torch.cuda.get_device_name(0)} (torch {torch.__version__})")
    return 0


def _steps_per_s(step, steps: int, warmup: int) -> float:
    import torch

    for _ in range(warmup):
        step()
    torch.cuda.synchronize()
    t0 = time.perf_counter()
    for _ in range(steps):
        step()
    torch.cuda.synchronize()
    return steps / (time.perf_counter() - t0)


def cmd_env(args) -> int:
    import torch

    from motif_rl.envs import make_env, make_maniskill_env

    n = args.num_envs
    raw = make_maniskill_env(ROBOT, TASK, num_envs=n, sim_backend="physx_cuda")
    raw.reset(seed=0)
    space = raw.unwrapped.single_action_space
    low = torch.as_tensor(space.low, device=raw.unwrapped.device)
    high = torch.as_tensor(space.high, device=raw.unwrapped.device)

    def raw_step():  # stepping past the time limit is fine for a rate (no resets timed)
        raw.step(low + torch.rand(n, low.numel(), device=low.device) * (high - low))

    raw_rate = _steps_per_s(raw_step, args.steps, args.warmup) * n
    raw.close()

    env = make_env(ROBOT, TASK, num_envs=n, sim_backend="physx_cuda", seed=0)
    state = {"td": env.reset()}

    def wrapped_step():
        td = state["td"]
        td.set("action", env.action_spec.rand())
        _, state["td"] = env.step_and_maybe_reset(td)

    wrapped_rate = _steps_per_s(wrapped_step, args.steps, args.warmup) * n
    env.close()
    print(f"{ROBOT}/{TASK} physx_cuda x {n} envs, {args.steps} steps after {args.warmup}")
    print(f"RESULT physx_cuda_raw_env_steps_per_s_{n}={raw_rate:.0f}")
    print(f"RESULT physx_cuda_env_steps_per_s_{n}={wrapped_rate:.0f}")
    print(f"RESULT physx_cuda_wrapper_ratio_{n}={wrapped_rate / raw_rate:.3f}")
    return 0


def stage3_overrides(args) -> list[str]:
    """The paper preset, made runnable without demos, images or pretrained weights."""
    return [
        "data.source=synthetic",
        "data.full_demos=10",
        "data.val_fraction=0.1",
        f"device={args.device}",
        "predictor.encoders.vision=none",
        "predictor.encoders.state=true",
        "predictor.encoders.language=fixed",
        f"policy.train.amp={'true' if args.amp == 'on' else 'false'}",
        f"policy.train.max_steps={args.steps}",
        f"policy.train.log_every={args.log_every}",
        "policy.train.val_batches=1",
        *([f"policy.train.batch_size={args.batch}"] if args.batch else []),
    ]


def steady_windows_per_s(metrics_csv: Path, batch: int) -> float:
    """Windows/s between the first and the last logged step, from the loop's cumulative
    ``train/windows_per_s`` (r_k = k * B / t_k, so t_k = k * B / r_k)."""
    rows = [line.split(",") for line in metrics_csv.read_text().splitlines()[1:]]
    rates = [(int(s), float(v)) for s, name, v in rows if name == "train/windows_per_s"]
    if len(rates) < 2:
        raise RuntimeError(f"{metrics_csv}: fewer than 2 windows_per_s rows; raise --steps")
    (k1, r1), (k2, r2) = rates[0], rates[-1]
    return (k2 - k1) * batch / (k2 * batch / r2 - k1 * batch / r1)


def cmd_train(args) -> int:
    with tempfile.TemporaryDirectory(prefix="gpu-check-train-") as tmp:
        os.environ.setdefault("MOTIF_HOME", str(Path(tmp) / "home"))
        return _train(args, Path(tmp))


def _train(args, tmp: Path) -> int:
    import torch

    from motif_rl.config import load_recipe
    from motif_rl.encoders import build_context_encoder
    from motif_rl.policy.conditioning import Conditioning
    from motif_rl.predictor.model import MotifPredictor
    from motif_rl.tokenizer.model import MotifTokenizer
    from motif_rl.train.policy import train_policy

    cfg = load_recipe("paper", stage3_overrides(args))
    enc = cfg.predictor.encoders
    torch.manual_seed(0)
    conditioning = Conditioning(
        build_context_encoder(enc),
        MotifPredictor(cfg.predictor.model, enc.context_dim, cfg.tokenizer.model.latent_dim),
        MotifTokenizer(cfg.tokenizer.model, cfg.data.window_size),
    )
    out = tmp / "policy"
    train_policy(cfg, cfg.policy, conditioning, out, progress=False)
    rate = steady_windows_per_s(out / "metrics.csv", cfg.policy.train.batch_size)
    tag = "bf16" if args.amp == "on" else "fp32"
    m = cfg.policy.model
    print(
        f"Stage III, paper sizes (DiT {m.num_layers} x {m.hidden_size}, batch "
        f"{cfg.policy.train.batch_size}), {tag}, {args.steps} steps on {args.device}"
    )
    print(f"RESULT stage3_paper_windows_per_s_{tag}={rate:.1f}")
    return 0


def _run_cli(words: list[str]) -> float:
    """Run ``motif-rl WORDS`` in a child process; returns its wall time (s); exits on failure."""
    t0 = time.perf_counter()
    rc = subprocess.run([sys.executable, "-m", "motif_rl.cli", *words]).returncode
    if rc != 0:
        raise SystemExit(f"motif-rl {words[0]} failed (exit {rc}); its error is above")
    return time.perf_counter() - t0


def cmd_eval(args) -> int:
    out = Path(args.out)
    n = args.num_envs
    wall = _run_cli(
        ["eval", "--policy", "hold", "--pairs", f"{ROBOT}:{TASK}", "--episodes", str(n)]
        + ["--num-envs", str(n), "--workers", "1", "--overwrite", "--out", str(out)]
    )
    results = json.loads((out / "results.json").read_text())
    pair = results["pairs"][f"{ROBOT}/{TASK}"]
    print(f"eval hold on {ROBOT}/{TASK}: {pair['episodes']} episodes in {wall:.1f} s")
    print(f"RESULT gpu_eval_wall_s_{n}={wall:.1f}")
    print(f"RESULT gpu_eval_episodes_per_min_{n}={60 * pair['episodes'] / wall:.1f}")
    print(f"RESULT gpu_eval_hold_success_once_pct={pair['success_once']:.1f}")
    return 0


def cmd_residual(args) -> int:
    out = Path(args.out)
    n = args.num_envs
    wall = _run_cli(
        ["residual", "--policy", "hold", "--robot", ROBOT, "--task", TASK]
        + ["--steps", str(args.steps), "--algo", "sac", "--out", str(out)]
        + [f"num_envs={n}", f"eval_num_envs={args.eval_num_envs}", "eval_episodes=50"]
        + ["device=cuda", "progress_bar=false", f"checkpoint_every={args.steps}"]
        + [f"sac.gradient_steps={max(1, n // 4)}", "sac.batch_size=1024"]
        + [f"sac.learning_starts={20 * n}"]
    )
    report = json.loads((out / "report.json").read_text())
    rate = report["env_steps"] / report["train_seconds"]
    print(
        f"residual SAC on {ROBOT}/{TASK}, {n} envs: {report['env_steps']} env steps in "
        f"{report['train_seconds']:.1f} s of training, {wall:.1f} s in all (two evaluations)"
    )
    print(f"RESULT residual_sac_env_steps_per_s_{n}={rate:.0f}")
    print(f"RESULT residual_wall_s_{n}={wall:.1f}")
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="part", required=True)
    sub.add_parser("cuda", help="exit 0 when CUDA is available, 3 when not").set_defaults(
        func=cmd_cuda
    )
    p = sub.add_parser("env", help="physx_cuda env steps/s through make_env")
    p.add_argument("--num-envs", type=int, default=256)
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--warmup", type=int, default=20)
    p.set_defaults(func=cmd_env)
    p = sub.add_parser("train", help="Stage III windows/s at the paper preset's sizes")
    p.add_argument("--amp", choices=["on", "off"], required=True, help="bf16 autocast")
    p.add_argument("--steps", type=int, default=60)
    p.add_argument("--log-every", type=int, default=10)
    p.add_argument("--device", default="cuda", help="cpu only to smoke-test this script")
    p.add_argument("--batch", type=int, default=0, help="0 = the preset's (64)")
    p.set_defaults(func=cmd_train)
    p = sub.add_parser("eval", help="motif-rl eval --policy hold --num-envs N on one pair")
    p.add_argument("--out", required=True)
    p.add_argument("--num-envs", type=int, default=50)
    p.set_defaults(func=cmd_eval)
    p = sub.add_parser("residual", help="motif-rl residual --policy hold num_envs=N (SAC)")
    p.add_argument("--out", required=True)
    p.add_argument("--num-envs", type=int, default=64)
    p.add_argument("--eval-num-envs", type=int, default=50)
    p.add_argument("--steps", type=int, default=6400)
    p.set_defaults(func=cmd_residual)
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
