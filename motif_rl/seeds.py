"""Episode seeds: demonstrations and evaluation never share one.

Demonstration attempts of a pair use seeds in ``[0, EVAL_SEED_OFFSET)``; evaluation
episodes use ``EVAL_SEED_OFFSET + i``. ManiSkill seeds each episode's layout from its
seed, so disjoint seeds mean no evaluation layout was seen in training (up to chance
coincidence of continuous samples).
"""

from __future__ import annotations

EVAL_SEED_OFFSET = 1_000_000


def demo_seed(base_seed: int, attempt: int) -> int:
    """Seed of the ``attempt``-th demo attempt of a pair generated with ``base_seed``."""
    seed = base_seed + attempt
    if not 0 <= seed < EVAL_SEED_OFFSET:
        raise ValueError(f"demo seed {seed} outside [0, {EVAL_SEED_OFFSET}): pick a smaller --seed")
    return seed


def eval_seed(base_seed: int, episode: int) -> int:
    """Seed of evaluation episode ``episode`` (always >= EVAL_SEED_OFFSET)."""
    if base_seed < 0 or episode < 0:
        raise ValueError("evaluation base seed and episode index must be >= 0")
    return EVAL_SEED_OFFSET + base_seed + episode


def is_eval_seed(seed: int) -> bool:
    return seed >= EVAL_SEED_OFFSET
