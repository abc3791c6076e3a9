"""The noise of a chunk in DETERMINISTIC rollouts: fresh for every chunk, yet a fixed function of
(``noise_seed``, the episode's seed, the env step the chunk is planned at). Used by the U-Net DP
(always) and the MOTIF flow sampler (``policy.actor.chunk_noise: per_chunk``).

    seed_b  = chunk_seed(noise_seed, episode_seed_b, step_b)        one per env (row b)
    gen_b   = torch.Generator().manual_seed(seed_b)
    x_K[b]  = randn(H, A_max, generator=gen_b)       then DDPM's step noise, from gen_b too

Why not one noise for every chunk (both actors until issue #19): a deterministic sampler (DDIM
with eta = 0, the flow's Euler steps) is a fixed map from its initial noise, so every chunk
carried that one draw's offset from the conditional mean and the offsets added up over an
episode (DDPM's chunks shared the offset of their one step-noise sequence the same way). On the
single-pair U-Net DP (panda/PushCube, DDIM 16 steps, 50 evaluation episodes) one draw gave 4 %,
a draw per chunk 76 %; on the K = 5 MOTIF policy per-chunk noise lifted Transfer 58.3 -> 70.0 %
(docs/results.md). The references draw ``torch.randn`` afresh for every chunk
(``haosulab/ManiSkill`` ``examples/baselines/diffusion_policy/train.py`` ``Agent.get_action``);
the seeding keeps rollouts repeatable, and independent of the order and batching of the
episodes.

The env step comes from :func:`count_episode_step`, run every env step by ``ChunkedActor`` (the
MOTIF actor: ``"policy_episode_step"``) or by the DP's observation history.
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from motif_rl import keys

CHUNK_SEED = "chunk_noise_seed"  # (B,) int64: the seed of each row's chunk noise (DETERMINISTIC)
EPISODE_STEP = "policy_episode_step"  # (B, 1) int64: env steps since is_init (ChunkedActor)


def chunk_seed(noise_seed: int, episode_seed: int, step: int) -> int:
    """The seed (0 .. 2**63 - 1) of the noise of the chunk planned at env ``step`` of the episode
    ``episode_seed``: numpy's SeedSequence mixes the three, so near values give unrelated
    seeds."""
    words = [int(v) & (2**64 - 1) for v in (noise_seed, episode_seed, step)]
    return int(np.random.SeedSequence(words).generate_state(1, np.uint64)[0]) >> 1


def chunk_generators(seeds: torch.Tensor) -> list[torch.Generator]:
    """One CPU generator per row, seeded with ``seeds`` (B,)."""
    return [torch.Generator().manual_seed(int(s)) for s in seeds.reshape(-1).tolist()]


def chunk_noise(generators: list[torch.Generator], shape: tuple[int, ...]) -> torch.Tensor:
    """x_K (B, *shape): row b drawn from ``generators[b]`` (which then goes on to DDPM's step
    noise)."""
    return torch.stack([torch.randn(shape, generator=g) for g in generators])


class ChunkSeeds(TensorDictModuleBase):
    """``"chunk_noise_seed"`` (B,) = :func:`chunk_seed` of ``noise_seed``, each row's
    ``episode_seed`` (0 when the env gives none) and its env step in the episode, read from
    ``step_key`` (0 without one: a served observation always gets the same noise). Both are read
    optionally, as the actor's history is."""

    def __init__(self, noise_seed: int, step_key: str | tuple[str, ...]):
        super().__init__()
        self.noise_seed, self.step_key = noise_seed, step_key
        self.in_keys = []  # optional: keys.EPISODE_SEED, step_key
        self.out_keys = [CHUNK_SEED]

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        B = td.batch_size[0]

        def per_row(key) -> list[int]:
            v = td.get(key, None)
            return [0] * B if v is None else v.reshape(B, -1)[:, 0].tolist()

        episode, step = per_row(keys.EPISODE_SEED), per_row(self.step_key)
        seeds = [chunk_seed(self.noise_seed, e, s) for e, s in zip(episode, step, strict=True)]
        td.set(CHUNK_SEED, torch.tensor(seeds, dtype=torch.int64, device=td.device))
        return td


def count_episode_step(
    td: TensorDictBase, key=EPISODE_STEP, is_init: torch.Tensor | None = None
) -> None:
    """``key`` (default ``"policy_episode_step"``, shaped like ``is_init``) in place: 0 where
    ``is_init`` (default: the td's), else the last step's value + 1 (0 when the key is new).
    Runs every env step, outside the chunk wrapper (which only hands its inner actor's chunk
    back)."""
    is_init = td.get(keys.IS_INIT) if is_init is None else is_init
    prev = td.get(key, None)
    if prev is None or prev.shape != is_init.shape:
        step = torch.zeros(is_init.shape, dtype=torch.int64, device=is_init.device)
    else:
        step = torch.where(is_init, torch.zeros_like(prev), prev + 1)
    td.set(key, step)
