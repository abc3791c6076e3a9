"""Held-out Stage II metrics, split by Full vs Few pairs (paper Table 2a allocation).

For each window: z = E_phi(window) (frozen target), z-hat = R_xi(context),
codes = nearest Stage I codebook entries of both. Reported per group (all / full / few, then
per robot: ``<robot>``, ``<robot>/full`` and ``<robot>/few``, so one robot's failing motif
prediction does not hide in the pooled numbers):

- ``loss_pred``:     1/M sum_m ||z-hat_m - z_m||^2           (the training objective)
- ``mse``:           mean over tokens and dims of (z-hat - z)^2
- ``code_accuracy``: share of tokens whose quantised prediction picks the target's code
- ``majority_code_accuracy``: the same for always predicting each token slot's most frequent
  target code in the group (a reference point: what ignoring the observation would give)
- ``windows``:       how many windows the group had
"""

from __future__ import annotations

import torch

from motif_rl import keys


def pair_kind_table(allocation: dict[str, dict[str, str]]) -> tuple[torch.Tensor, list[str]]:
    """(R, T) int table: 0 = full, 1 = few, 2 = none/absent, indexed by ROBOT_ID, TASK_ID."""
    from motif_rl.embodiment import list_embodiments
    from motif_rl.envs.spec import list_tasks

    kinds = ["full", "few", "none"]
    robots, tasks = list_embodiments(), list_tasks()
    table = torch.full((len(robots), len(tasks)), 2, dtype=torch.long)
    for r, robot in enumerate(robots):
        for t, task in enumerate(tasks):
            table[r, t] = kinds.index(allocation.get(robot, {}).get(task, "none"))
    return table, kinds


def _group_metrics(sq: torch.Tensor, hit: torch.Tensor, codes: torch.Tensor) -> dict[str, float]:
    # sq (N, M, d), hit (N, M) bool, codes (N, M) target codes
    majority = torch.stack([torch.bincount(codes[:, m]).argmax() for m in range(codes.shape[1])])
    return {
        "loss_pred": float(sq.sum(-1).mean()),
        "mse": float(sq.mean()),
        "code_accuracy": float(hit.float().mean()),
        "majority_code_accuracy": float((codes == majority).float().mean()),
        "windows": int(sq.shape[0]),
    }


@torch.no_grad()
def evaluate_predictor(
    loss_module,
    source,
    allocation: dict,
    *,
    num_windows: int = 2048,
    batch_size: int = 256,
    seed: int = 0,
    device="cpu",
    progress: bool = False,
) -> dict[str, dict[str, float]]:
    """``{"all": {...}, "full": {...}, "few": {...}}`` over ``num_windows`` windows of
    ``source``."""
    from motif_rl.progress import progress_bar

    tokenizer = loss_module.tokenizer
    table, kinds = pair_kind_table(allocation)
    was_training = loss_module.training
    loss_module.eval()
    gen = torch.Generator().manual_seed(seed)
    sqs, hits, codes, kind, robot = [], [], [], [], []
    batches = max(1, -(-num_windows // batch_size))
    for _ in progress_bar(range(batches), desc="eval predictor", disable=not progress):
        batch = source.sample(batch_size, gen).to(device)
        loss_module(batch)
        td = loss_module.last_batch
        z, z_hat = td.get(keys.MOTIF_Z_E), td.get(keys.MOTIF_PRED)
        _, code_hat = tokenizer.quantizer.quantize(
            z_hat
        )  # quantised prediction z~_q -> codes (B, M)
        _, code = tokenizer.quantizer.quantize(z)
        sqs.append((z_hat - z).pow(2).cpu())
        hits.append((code_hat == code).cpu())
        codes.append(code.cpu())
        kind.append(table[td.get(keys.ROBOT_ID).cpu(), td.get(keys.TASK_ID).cpu()])
        robot.append(td.get(keys.ROBOT_ID).cpu().reshape(-1))
    loss_module.train(was_training)
    sq, hit, code, kind, robot = (
        torch.cat(sqs)[:num_windows],
        torch.cat(hits)[:num_windows],
        torch.cat(codes)[:num_windows],
        torch.cat(kind)[:num_windows],
        torch.cat(robot)[:num_windows],
    )

    def group(sel):
        return _group_metrics(sq[sel], hit[sel], code[sel]) if bool(sel.any()) else {"windows": 0}

    out = {"all": _group_metrics(sq, hit, code)}
    for k, name in enumerate(kinds[:2]):
        out[name] = group(kind == k)
    from motif_rl.embodiment import list_embodiments

    for r, name in enumerate(list_embodiments()):
        if bool((robot == r).any()):
            out[name] = group(robot == r)
            out[f"{name}/full"] = group((robot == r) & (kind == 0))
            out[f"{name}/few"] = group((robot == r) & (kind == 1))
    return out


def format_metrics(metrics: dict[str, dict[str, float]]) -> str:
    lines = [
        f"{'group':<14} {'windows':>8} {'loss_pred':>10} {'mse':>10} {'code_acc':>9} "
        f"{'majority':>9}"
    ]
    for group, m in metrics.items():
        if m.get("windows", 0) == 0:
            lines.append(f"{group:<14} {0:>8}")
            continue
        lines.append(
            f"{group:<14} {m['windows']:>8} {m['loss_pred']:>10.4f} {m['mse']:>10.5f} "
            f"{m['code_accuracy']:>9.3f} {m['majority_code_accuracy']:>9.3f}"
        )
    return "\n".join(lines)
