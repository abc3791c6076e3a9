"""Held-out action-chunk error of trained policies: an offline check before (or in place of)
rollouts.

For ``--windows`` held-out Stage III windows of a recipe's split, each policy samples its
action chunk from the window's observation (fixed initial noise, the same for every policy)
and the masked MSE to the demonstrated chunk is reported in normalised action units, for all
windows and for the Full / Few pairs (paper Table 2a allocation). Two references frame the
numbers: the all-zero chunk (the middle of the action range) and the chunk that repeats the
demonstrated first action (what a policy that stops moving would score).

    .venv/bin/python scripts/chunk_error.py --recipe sim-interleaved-cpu \\
        --policy runs/sim-interleaved-cpu/99a852b8cf/policy/checkpoints/step_00004700 \\
        --dp runs/_stages/baseline_dp/6b2fa80bb4b2/checkpoints/step_00004700 \\
        data.dataset_dir=/tmp/demos_clean

MOTIF policies are sampled as deployed (4 Euler steps, predicted motifs from the Stage II
checkpoint they were trained with); the DP baseline with DDIM (its configured steps, or each of
``--ddim-steps``) and with DDPM (all training steps): the transformer DP with posterior means, the
U-Net DP (``baseline_dp.arch=unet``) with seeded step noise, from its EMA weights and the To-step
observation history of each window, scored on the actions it executes from t on (its chunk
starts at t - To + 1: H - To + 1 = 15 of the 16 demonstrated steps by default).

``bias`` is the RMS over action dims of the mean signed error over the windows: what a shared
shift of every chunk looks like. ``--shared-noise`` starts every window from one noise draw (and,
for the U-Net's DDPM, one step-noise sequence), as a DETERMINISTIC rollout did for every chunk
before issue #19; without it each window has its own. Issue #19's numbers (the single-pair U-Net
DP, DDIM 16 vs DDPM; ``--recipe`` may be the checkpoint itself, its config.json the recipe)::

    .venv/bin/python scripts/chunk_error.py --recipe CKPT --dp CKPT --ddim-steps 16,32,100 \\
        --ddim-spacing leading,trailing,linspace --windows 128 --seed 0 [--shared-noise]

Windows are normalised with the training split's min/max (what every policy was trained on),
also for the held-out episodes.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from motif_rl import keys
from motif_rl.data.history import HISTORY, HistorySource


def masked_mse_by_group(pred: torch.Tensor, batch, group: torch.Tensor) -> dict[str, float]:
    """Masked MSE over real chunk steps and action dims: {"all", "full", "few"} (group 0 = full,
    1 = few). A ``pred`` shorter than the demonstrated chunk is scored on its first steps."""
    x1, step_mask, dim_mask = (
        batch[keys.ACTION_CHUNK],
        batch[keys.ACTION_CHUNK_MASK],
        batch[keys.ACTION_DIM_MASK],
    )
    n = min(pred.shape[1], x1.shape[1])
    pred, x1, step_mask = pred[:, :n], x1[:, :n], step_mask[:, :n]
    w = (step_mask.bool()[:, :, None] & dim_mask.bool()[:, None, :]).float()
    err = ((pred - x1) ** 2 * w).sum((1, 2))
    n = w.sum((1, 2))
    out = {"all": float(err.sum() / n.sum())}
    for g, name in ((0, "full"), (1, "few")):
        sel = group == g
        out[name] = float(err[sel].sum() / n[sel].sum()) if bool(sel.any()) else float("nan")
    signed = ((pred - x1) * w).sum((0, 1)) / w.sum((0, 1)).clamp(min=1)  # (A,) mean error
    real = w.sum((0, 1)) > 0
    out["bias"] = float(signed[real].pow(2).mean().sqrt())
    return out


def recipe_config(recipe: str, overrides: list[str]):
    """A recipe name / .yaml path, or a checkpoint directory: the recipe in its config.json."""
    path = Path(recipe) / "config.json"
    if not path.is_file():
        from motif_rl.config import load_recipe

        return load_recipe(recipe, overrides)
    from motif_rl.config.overrides import apply_overrides, from_dict
    from motif_rl.config.recipe import RecipeConfig

    data = json.loads(path.read_text())
    data.pop("baseline_dp", None)
    return apply_overrides(from_dict(RecipeConfig, data), overrides)


def motif_chunks(ckpt_dir: str, batch, noise: torch.Tensor) -> torch.Tensor:
    from motif_rl.checkpoint import load_checkpoint
    from motif_rl.policy.actor import policy_from_checkpoint
    from motif_rl.policy.conditioning import load_conditioning
    from motif_rl.policy.flow import FlowMatching

    ckpt = load_checkpoint(ckpt_dir)
    policy, pcfg = policy_from_checkpoint(ckpt)
    td = load_conditioning(ckpt.manifest["conditioning"]["predictor_checkpoint"]).module(
        pcfg.motif
    )(batch.clone())
    dim_mask = batch[keys.ACTION_DIM_MASK]
    motif = td[keys.MOTIF_Z_Q] if policy.uses_motifs else None
    # what the DiT cross-attends to: the frozen Stage II tokens and/or its own task-state tokens
    context, context_mask = policy.policy_context(
        td[keys.CONTEXT_TOKENS],
        td[keys.CONTEXT_MASK],
        td[keys.TASK_STATE],
        td[keys.TASK_STATE_MASK],
        td[keys.TCP_POSE],
    )
    chunk = policy.sample(
        FlowMatching.from_config(pcfg.flow),
        td[keys.PROPRIO],
        td[keys.ROBOT_ID].reshape(-1),
        motif,
        context,
        context_mask,
        noise=noise,
        action_dim_mask=dim_mask,
    )
    return chunk * dim_mask[:, None, :]


def dp_chunks(
    ckpt_dir: str,
    batch,
    noise: torch.Tensor,
    seed: int = 1,
    ddim_steps: list[int] | None = None,
    shared: bool = False,
    spacings: list[str] | None = None,
) -> dict[str, torch.Tensor]:
    """{row name: chunk}: DDIM with each of ``ddim_steps`` (None: the config's) and DDPM.
    shared: the U-Net starts every window from one noise (and DDPM step-noise) draw; spacings:
    the U-Net's DDIM timestep spacings (None: "leading", the actor's)."""
    from motif_rl.baselines.actor import dp_from_checkpoint
    from motif_rl.baselines.schedulers import denoise, inference_scheduler
    from motif_rl.baselines.unet_policy import UNetDiffusionPolicy
    from motif_rl.checkpoint import load_checkpoint
    from motif_rl.policy.chunk_noise import chunk_generators, chunk_noise, chunk_seed

    dp, dcfg = dp_from_checkpoint(load_checkpoint(ckpt_dir))
    dim_mask = batch[keys.ACTION_DIM_MASK]
    steps_list = ddim_steps or [dcfg.ddim_steps]
    if isinstance(dp, UNetDiffusionPolicy):
        To = dp.obs_horizon
        h = batch[HISTORY]
        cond = dp.global_cond(
            *(h[k][:, -To:] for k in (keys.PROPRIO, keys.TCP_POSE, keys.TASK_STATE)),
            h[keys.TASK_STATE_MASK][:, -To:],
            batch[keys.ROBOT_ID],
        )
        B, shape = noise.shape[0], (dp.pred_horizon, dp.action_dim_max)
        seeds = torch.tensor([seed if shared else chunk_seed(seed, w, 0) for w in range(B)])
        x = chunk_noise(chunk_generators(seeds), shape)
        out = {}
        runs = [("ddim", n, sp) for n in steps_list for sp in spacings or ["leading"]]
        runs.append(("ddpm", dcfg.num_train_steps, ""))
        mask = dim_mask.bool()
        for sampler, steps, spacing in runs:
            gens = chunk_generators(seeds)  # each run: the same x_K, then DDPM's step noise
            chunk_noise(gens, shape)
            sch = inference_scheduler(sampler, dcfg.num_train_steps, steps, spacing or "leading")
            # what UNetDiffusionPolicy.sample runs, with the scheduler of this row
            chunk = denoise(lambda a, k: dp.unet(a, k, cond), x * mask[:, None, :], sch, mask, gens)
            name = f"DDIM {steps} steps, {spacing}" if sampler == "ddim" else f"DDPM {steps} steps"
            out[f"DP U-Net, {name}"] = chunk[:, To - 1 :]
        return out
    obs = (
        batch[keys.PROPRIO],
        batch[keys.ROBOT_ID],
        batch[keys.TCP_POSE],
        batch[keys.TASK_STATE],
        batch[keys.TASK_STATE_MASK],
    )
    mask = dim_mask[:, None, :]
    ddim = {
        f"DP, DDIM {n} steps": dp.sample(*obs, noise, sampler="ddim", steps=n) * mask
        for n in steps_list
    }
    return {
        **ddim,
        f"DP, DDPM {dcfg.num_train_steps} steps": dp.sample(
            *obs, noise, sampler="ddpm", stochastic=False
        )
        * mask,
    }


def history_horizon(dp_paths: list[str]) -> int:
    """The longest observation history any of the DP checkpoints needs (1 without a U-Net)."""
    from motif_rl.checkpoint import load_checkpoint

    return max(
        [int(load_checkpoint(p).manifest["shapes"].get("obs_horizon", 1)) for p in dp_paths] or [1]
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--recipe",
        required=True,
        help="the recipe whose data split the policies were trained on (a name, a .yaml, or a "
        "checkpoint directory: the recipe in its config.json)",
    )
    ap.add_argument(
        "--policy",
        action="append",
        default=[],
        help="a MOTIF / no-motif Stage III checkpoint (repeatable)",
    )
    ap.add_argument(
        "--dp",
        action="append",
        default=[],
        help="a Diffusion Policy baseline checkpoint (repeatable)",
    )
    ap.add_argument(
        "--ddim-steps",
        default="",
        help="DDIM steps of the DP rows, comma-separated (default: each checkpoint's ddim_steps)",
    )
    ap.add_argument(
        "--ddim-spacing",
        default="leading",
        help="the U-Net DP's DDIM timestep spacings, comma-separated: leading (the actor's), "
        "trailing, linspace",
    )
    ap.add_argument(
        "--shared-noise",
        action="store_true",
        help="start every window from one noise draw (the pre-#19 DETERMINISTIC rollouts)",
    )
    ap.add_argument("--windows", type=int, default=256, help="held-out windows")
    ap.add_argument(
        "--seed",
        type=int,
        default=1,
        help="seed of the window draw and of the shared initial noise",
    )
    ap.add_argument(
        "--by-robot",
        action="store_true",
        help="also print the table for each robot's windows",
    )
    ap.add_argument(
        "overrides",
        nargs="*",
        metavar="key=value",
        help="recipe overrides, e.g. data.dataset_dir=/tmp/demos",
    )
    args = ap.parse_args()
    from motif_rl.data.sources import load_split
    from motif_rl.predictor.metrics import pair_kind_table

    torch.set_num_threads(1)
    torch.manual_seed(args.seed)
    cfg = recipe_config(args.recipe, args.overrides)
    try:
        ddim_steps = [int(n) for n in args.ddim_steps.split(",") if n.strip()]
    except ValueError:
        ap.error(f"--ddim-steps must be integers separated by commas, got {args.ddim_steps!r}")
    from motif_rl.baselines.schedulers import DDIM_SPACINGS

    spacings = [sp.strip() for sp in args.ddim_spacing.split(",") if sp.strip()]
    if not spacings or any(sp not in DDIM_SPACINGS for sp in spacings):
        ap.error(f"--ddim-spacing takes {', '.join(DDIM_SPACINGS)}, got {args.ddim_spacing!r}")
    train_stats = load_split(cfg.data, "train", progress=False).stats
    To = history_horizon(args.dp)
    # the Stage III windows of the held-out episodes + their To-step observation history
    held_out = load_split(cfg.data, "val" if cfg.data.val_fraction > 0 else "train", progress=False)
    val = HistorySource(held_out, cfg.data, To, To, train_stats)
    batch = val.sample(args.windows, torch.Generator().manual_seed(args.seed))
    table, _ = pair_kind_table(cfg.data.allocation)
    group = table[batch[keys.ROBOT_ID].reshape(-1).long(), batch[keys.TASK_ID].reshape(-1).long()]
    x1 = batch[keys.ACTION_CHUNK]
    noise = torch.randn_like(x1[:1]).expand_as(x1) if args.shared_noise else torch.randn_like(x1)
    noise = noise * batch[keys.ACTION_DIM_MASK][:, None, :]
    rows = {
        "reference: all-zero chunk": torch.zeros_like(x1),
        "reference: repeat the first demonstrated action": x1[:, :1].expand_as(x1),
    }
    with torch.no_grad():
        for path in args.policy:
            rows[f"MOTIF-family policy {path}"] = motif_chunks(path, batch, noise)
        for path in args.dp:
            rows.update(
                {
                    f"{k} {path}": v
                    for k, v in dp_chunks(
                        path, batch, noise, args.seed, ddim_steps, args.shared_noise, spacings
                    ).items()
                }
            )
    print(
        f"held-out chunk MSE (normalised actions), {args.windows} windows of {args.recipe} "
        f"({int((group == 0).sum())} Full, {int((group == 1).sum())} Few), "
        f"{'one shared noise' if args.shared_noise else 'a noise per window'}"
    )
    print(f"{'all':>8s} {'full':>8s} {'few':>8s} {'bias':>8s}  what")
    for name, pred in rows.items():
        m = masked_mse_by_group(pred, batch, group)
        print(f"{m['all']:8.4f} {m['full']:8.4f} {m['few']:8.4f} {m['bias']:8.4f}  {name}")
    if args.by_robot:
        from motif_rl.embodiment import robot_table

        robot_id = batch[keys.ROBOT_ID].reshape(-1).long()
        for r in sorted(set(robot_id.tolist())):
            sel = robot_id == r
            print(f"\n{robot_table()[r]}: {int(sel.sum())} windows")
            for name, pred in rows.items():
                m = masked_mse_by_group(pred[sel], batch[sel], group[sel])
                print(f"{m['all']:8.4f} {m['full']:8.4f} {m['few']:8.4f} {m['bias']:8.4f}  {name}")


if __name__ == "__main__":
    main()
