"""Scaling past one process on existing engines: torchrun + DistributedDataParallel for the three
stages and the DP baseline, per-rank window sampling (docs/scaling.md; the sharded evaluation is
``motif_rl.eval.distributed``).

- ``context``: :class:`DistContext` (rank, world size, local rank, device, is_main) from torchrun's
  environment, logged-scalar all-reduce, rank-0-only checkpoints/metrics, per-rank seeds, bf16
  autocast;
- ``ddp``: :func:`wrap_ddp` (DDP around a TorchRL loss module), :func:`sync_from_main`;
- ``launch``: ``--nproc N`` re-launches a command under ``torch.distributed.run`` (stdlib only).

Names are loaded lazily so that the CLI can import ``launch`` without torch.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "DistContext": "context",
    "launched_by_torchrun": "context",
    "shutdown": "context",
    "wrap_ddp": "ddp",
    "sync_from_main": "ddp",
    "parameters_in_sync": "ddp",
}


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"motif_rl.distributed.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'motif_rl.distributed' has no attribute {name!r}")


__all__ = sorted(_EXPORTS)
