"""Distributed evaluation: the pairs of one ``motif-rl eval`` spread over torchrun ranks.

    torchrun --nnodes 2 --nproc-per-node 4 ... -m motif_rl.cli eval --policy CKPT --out /shared/eval

    rank 0      claims --out (eval_run.json), lists the pending pairs, broadcasts them
    rank r      evaluates pending[r::world] with the ordinary runner (one process per pair,
                --workers at a time), each pair into --out/pairs/<robot>__<Task>.json
    rank 0      after a barrier: results.json, tables and plots from every finished pair

The output dir must be one folder every rank can write (a shared filesystem across nodes).
Resume and crash handling are the runner's: rerunning the same command evaluates only the
pairs without a result file. Collectives are tiny (gloo, even on GPU nodes).
"""

from __future__ import annotations

import math
import os

import torch.distributed as dist

from motif_rl.distributed.context import DistContext, launched_by_torchrun, shutdown


def _pin_gpu(local_rank: int) -> None:
    """This rank's pair workers see one GPU (the local rank's), so ranks on a node share the
    GPUs out."""
    import torch

    visible = os.environ.get("CUDA_VISIBLE_DEVICES")
    ids = visible.split(",") if visible else [str(i) for i in range(torch.cuda.device_count())]
    if len(ids) > 1:
        os.environ["CUDA_VISIBLE_DEVICES"] = ids[local_rank % len(ids)]


def run_distributed_evaluation(
    request, progress: bool = True, ctx: DistContext | None = None
) -> dict | None:
    """Evaluate ``request`` (an ``EvalRequest``) with every rank of the torchrun job; returns
    results.json's dict on rank 0 and None on the others. Without torchrun: ``run_evaluation``."""
    from motif_rl.eval.policies import policy_allocation
    from motif_rl.eval.protocol import PAPER_ALLOCATION, check_pairs
    from motif_rl.eval.resume import claim_output_dir, pending_pairs
    from motif_rl.eval.runner import evaluate_pairs, run_evaluation, write_reports

    if ctx is None and not launched_by_torchrun():
        return run_evaluation(request, progress=progress)
    own_group = ctx is None and not dist.is_initialized()  # this call starts (and ends) the group
    if ctx is None:
        # The barrier below waits for the slowest shard: at most ceil(pairs / ranks / workers)
        # pair timeouts.
        world = int(os.environ["WORLD_SIZE"])
        timeout = (
            math.ceil(len(request.pairs) / world / request.workers) + 1
        ) * request.pair_timeout_s + 600
        ctx = DistContext.from_env("cpu", timeout_s=timeout)
    allocation = request.allocation or policy_allocation(request.policy) or PAPER_ALLOCATION
    check_pairs(allocation, request.pairs)
    if ctx.is_main:
        claim_output_dir(request.out, request.identity(), overwrite=request.overwrite)
    todo = ctx.broadcast_object(pending_pairs(request.out, request.pairs) if ctx.is_main else None)
    shard = [tuple(p) for p in todo[ctx.rank :: ctx.world_size]]
    if request.num_envs > 1:
        _pin_gpu(ctx.local_rank)
    if shard:
        evaluate_pairs(
            request, shard, allocation, progress=progress and ctx.is_main, total=len(shard)
        )  # rank 0's bar
    ctx.barrier()
    results = write_reports(request, allocation) if ctx.is_main else None
    if own_group:
        shutdown()
    return results
