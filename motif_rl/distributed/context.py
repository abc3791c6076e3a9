"""``DistContext``: who this process is in a ``torchrun`` job; the few collectives the loops use.

    torchrun --nproc-per-node N -m motif_rl.cli train tokenizer --recipe cpu
        -> every process: RANK, WORLD_SIZE, LOCAL_RANK, MASTER_ADDR/PORT in its environment
        -> DistContext.from_env(device) joins the process group (gloo on CPU, NCCL on CUDA)

Without those variables (a plain ``motif-rl train ...``) it is a one-process context whose
collectives do nothing, so the stage loops read the same with one rank or many.
"""

from __future__ import annotations

import contextlib
import gc
import os
from dataclasses import dataclass
from datetime import timedelta
from pathlib import Path

import torch
import torch.distributed as dist


def launched_by_torchrun() -> bool:
    """True inside a process started by ``torchrun`` / ``torch.distributed.run`` with several
    ranks."""
    return int(os.environ.get("WORLD_SIZE", "1")) > 1


@dataclass(frozen=True)
class DistContext:
    """Rank, world size and device of this process; collectives that are no-ops on one rank."""

    rank: int = 0  # global rank (0 .. world_size-1)
    world_size: int = 1  # processes in the job (nodes x processes per node)
    local_rank: int = 0  # rank on this node (picks the GPU)
    device: torch.device = torch.device("cpu")  # where this rank's model and batches live
    backend: str | None = None  # "gloo" / "nccl" when distributed, else None
    amp: bool = False  # bf16 autocast of the forward pass (only ever True on CUDA)

    # -- construction --------------------------------------------------------------------------
    @classmethod
    def from_env(
        cls, device: torch.device | str = "cpu", amp: bool = False, timeout_s: float = 1800.0
    ) -> DistContext:
        """Join the torchrun job described by the environment (if any) and pick this rank's device.

        device: the run's resolved device (``cpu`` / ``cuda`` / ``cuda:N``); under torchrun a CUDA
            device becomes ``cuda:LOCAL_RANK``. amp: bf16 autocast wanted (used on CUDA only).
        """
        device = torch.device(device)
        if dist.is_available() and dist.is_initialized():
            rank, world = dist.get_rank(), dist.get_world_size()
            local = int(os.environ.get("LOCAL_RANK", rank))
        elif launched_by_torchrun():
            rank, world, local = (
                int(os.environ["RANK"]),
                int(os.environ["WORLD_SIZE"]),
                int(os.environ.get("LOCAL_RANK", "0")),
            )
        else:
            rank, world, local = 0, 1, 0
        backend = None
        if world > 1:
            if device.type == "cuda":
                if local >= torch.cuda.device_count():
                    raise RuntimeError(
                        f"rank {rank} has LOCAL_RANK={local} but this node has "
                        f"{torch.cuda.device_count()} CUDA devices: start at most that many "
                        "processes per node (--nproc-per-node)"
                    )
                device = torch.device("cuda", local)
                torch.cuda.set_device(device)
            backend = "nccl" if device.type == "cuda" and dist.is_nccl_available() else "gloo"
            if not dist.is_initialized():
                dist.init_process_group(backend, timeout=timedelta(seconds=timeout_s))
            else:
                backend = dist.get_backend()
        return cls(
            rank=rank,
            world_size=world,
            local_rank=local,
            device=device,
            backend=backend,
            amp=bool(amp) and device.type == "cuda",
        )

    # -- who am I ------------------------------------------------------------------------------
    @property
    def distributed(self) -> bool:
        return self.world_size > 1

    @property
    def is_main(self) -> bool:
        """Rank 0: the one that logs, writes checkpoints and shows progress bars."""
        return self.rank == 0

    def effective_batch_size(self, batch_size: int) -> int:
        """Windows per optimiser step over all ranks (``batch_size`` is per rank)."""
        return batch_size * self.world_size

    def manifest_fields(self, batch_size: int, lr: float) -> dict:
        """What a checkpoint manifest records about the run's parallelism:
        ``{"distributed": {...}}`` under torchrun, nothing for one process."""
        if not self.distributed:
            return {}
        return {
            "distributed": {
                "world_size": self.world_size,
                "backend": self.backend,
                "batch_size_per_rank": batch_size,
                "effective_batch_size": self.effective_batch_size(batch_size),
                "lr": lr,
                "amp_bf16": self.amp,
            }
        }

    def announce(self, name: str, batch_size: int, lr: float, amp_asked: bool = False) -> None:
        """Print (rank 0) the effective batch size and the learning rate the run trains with."""
        if not self.is_main:
            return
        where = (
            f"{self.world_size} ranks ({self.backend}, {self.device.type})"
            if self.distributed
            else f"1 process ({self.device})"
        )
        amp = (
            "bf16 autocast on"
            if self.amp
            else ("bf16 autocast asked but off (CUDA only)" if amp_asked else "fp32")
        )
        print(
            f"[train {name}] {where}: batch {batch_size} per rank x {self.world_size} = effective "
            f"batch {self.effective_batch_size(batch_size)}; peak lr {lr:g} (not rescaled with "
            f"the batch); {amp}",
            flush=True,
        )

    # -- collectives (no-ops on one rank) ------------------------------------------------------
    def barrier(self) -> None:
        if self.distributed:
            dist.barrier()

    def mean(self, values: dict[str, float]) -> dict[str, float]:
        """Mean of each scalar over the ranks (for logging); every rank must pass the same keys."""
        if not self.distributed or not values:
            return values
        names = sorted(values)
        t = torch.tensor(
            [float(values[k]) for k in names], dtype=torch.float64, device=self._comm_device
        )
        dist.all_reduce(t, op=dist.ReduceOp.SUM)
        return {k: float(v) / self.world_size for k, v in zip(names, t.tolist())}

    def all_gather_object(self, obj) -> list:
        """``[obj of rank 0, obj of rank 1, ...]`` on every rank (``[obj]`` on one)."""
        if not self.distributed:
            return [obj]
        out = [None] * self.world_size
        dist.all_gather_object(out, obj)
        return out

    def broadcast_object(self, obj):
        """Rank 0's ``obj`` on every rank."""
        if not self.distributed:
            return obj
        box = [obj if self.is_main else None]
        dist.broadcast_object_list(box, src=0)
        return box[0]

    @property
    def _comm_device(self) -> torch.device:
        return self.device if self.backend == "nccl" else torch.device("cpu")

    # -- helpers the loops call ----------------------------------------------------------------
    def main_first(self, fn):
        """``fn()`` on rank 0 first (it builds shared caches, e.g. the demo memmap), then on each
        node's local rank 0, then on the others, which then find the caches built."""
        if not self.distributed:
            return fn()
        phase = 0 if self.is_main else (1 if self.local_rank == 0 else 2)
        out = None
        for p in range(3):
            if p == phase:
                out = fn()
            dist.barrier()
        return out

    def seed_rank(self, seed: int, generator: torch.Generator) -> torch.Generator:
        """Rank r > 0 re-seeds torch/numpy/python and its window generator from ``seed + r``, so
        ranks draw different windows (a distributed sampler over the replay buffer) and different
        noise; rank 0 keeps ``generator`` (a one-rank run is unchanged). Call after the models are
        built, so every rank starts from the same weights."""
        if self.rank == 0:
            return generator
        from motif_rl.rng import seed_everything

        generator.set_state(
            seed_everything(seed + self.rank).get_state()
        )  # in place: closures holding it see the change
        return generator

    def rank_rng_states(self, generator: torch.Generator) -> list[dict] | None:
        """Every rank's RNG states (collective) for the checkpoint's ``train_state``; None on one
        rank."""
        if not self.distributed:
            return None
        from motif_rl.rng import capture_rng

        return self.all_gather_object(capture_rng(generator))

    def restore_rank_rng(
        self, train_state: dict, generator: torch.Generator, seed: int, step: int
    ) -> None:
        """After a resume: rank r > 0 takes back its own RNG states (rank 0's came with the
        checkpoint's ``rng``). A checkpoint written by another number of ranks has none for this
        rank: its streams restart from ``seed + r + step`` (rank 0 continues exactly)."""
        if self.rank == 0:
            return
        from motif_rl.rng import restore_rng, seed_everything

        states = train_state.get("rank_rng") or []
        if len(states) == self.world_size:
            restore_rng(states[self.rank], generator)
        else:
            generator.set_state(seed_everything(seed + self.rank + step).get_state())

    def save_on_main(self, save, step: int, generator: torch.Generator) -> Path:
        """Gather every rank's RNG states, let rank 0 write the checkpoint ``save(step, rank_rng)``,
        and hand its path to all ranks (which wait for it)."""
        rank_rng = self.rank_rng_states(generator)
        path = save(step, rank_rng) if self.is_main else None
        return Path(self.broadcast_object(str(path)))

    def autocast(self):
        """bf16 autocast on CUDA when ``amp`` is on; otherwise a no-op context."""
        return (
            torch.autocast("cuda", dtype=torch.bfloat16) if self.amp else contextlib.nullcontext()
        )


def shutdown() -> None:
    """Leave the process group (end of a torchrun command); a no-op outside one.

    Free every DDP wrapper before calling it (collected garbage included, done here): a wrapper
    that outlives the group holds its last reference, and freeing it then can deadlock (the gloo
    worker thread waits for the GIL that the freeing thread holds; seen with torch 2.13).
    """
    if dist.is_available() and dist.is_initialized():
        gc.collect()
        dist.destroy_process_group()
