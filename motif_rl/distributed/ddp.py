"""DistributedDataParallel around the stages' TorchRL loss modules.

    loss_td = loss_module(batch)             one process: the module itself
    loss_td = wrap_ddp(loss_module, ctx)(batch)   N ranks: DDP averages the gradients in backward

Only the *training* forward goes through the wrapper; checkpoints, validation and the NaN
guard keep using the plain modules, so no ``module.`` prefix ever reaches a state dict.
"""

from __future__ import annotations

import torch
import torch.distributed as dist
from tensordict import TensorDict
from torch import nn
from torch.nn.parallel import DistributedDataParallel

from motif_rl.distributed.context import DistContext


class _DictOutput(nn.Module):
    """The loss module with its TensorDict output handed over as a dict.

    Why: DDP looks for the graph's output tensors in tensors, lists and dicts only; with a
    TensorDict output and ``find_unused_parameters`` it would see none and sync too early.
    """

    def __init__(self, loss_module: nn.Module):
        super().__init__()
        self.loss_module = loss_module

    def forward(self, batch):
        return dict(self.loss_module(batch).items())


class DDPLoss(nn.Module):
    """``forward(batch) -> TensorDict`` of loss terms, like the wrapped loss module, with DDP's
    gradient all-reduce in backward.

    find_unused_parameters: True where a forward may leave parameters out, e.g. Stage III's
    per-robot projectors when a rank's batch holds no window of that robot (costs one graph walk
    a step).
    """

    def __init__(
        self, loss_module: nn.Module, ctx: DistContext, find_unused_parameters: bool = True
    ):
        super().__init__()
        device_ids = [ctx.device.index] if ctx.device.type == "cuda" else None
        self.ddp = DistributedDataParallel(
            _DictOutput(loss_module),
            device_ids=device_ids,
            find_unused_parameters=find_unused_parameters,
        )

    def forward(self, batch) -> TensorDict:
        return TensorDict(self.ddp(batch), batch_size=[])


def wrap_ddp(
    loss_module: nn.Module, ctx: DistContext, find_unused_parameters: bool = True
) -> nn.Module:
    """The module the training step calls: ``loss_module`` on one rank, a ``DDPLoss`` on several.

    Wrapping broadcasts rank 0's parameters and buffers to the others (collective).
    """
    return DDPLoss(loss_module, ctx, find_unused_parameters) if ctx.distributed else loss_module


@torch.no_grad()
def sync_from_main(module: nn.Module, ctx: DistContext) -> None:
    """Copy rank 0's parameters and buffers of ``module`` to every rank (in place; collective).

    For state changed outside autograd, which DDP does not average: e.g. the VQ codebook's
    data-dependent init and dead-code re-seeding, drawn from each rank's own batch.
    """
    if not ctx.distributed:
        return
    for tensor in module.state_dict().values():
        if ctx.backend == "nccl" or tensor.device.type == "cpu":
            dist.broadcast(tensor, src=0)
        else:  # gloo with CUDA tensors: go through the CPU
            host = tensor.cpu()
            dist.broadcast(host, src=0)
            tensor.copy_(host)


def parameters_in_sync(module: nn.Module, ctx: DistContext) -> bool:
    """True when every rank holds the same parameters of ``module`` (collective; sha256 of the
    weights)."""
    if not ctx.distributed:
        return True
    from motif_rl.encoders.frozen import state_sha256

    return len(set(ctx.all_gather_object(state_sha256(module)))) == 1
