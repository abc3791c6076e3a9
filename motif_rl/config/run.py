"""The ``run:`` section: what ``motif-rl run`` does around the training stages."""

from __future__ import annotations

from dataclasses import dataclass

from motif_rl.config.validate import check as _check

METHODS = ("motif", "diffusion-policy")


@dataclass
class RunConfig:
    """Which method a recipe trains, and its demonstration generation and evaluation settings."""

    # "motif" (Stages I -> II -> III; policy.motif picks predicted/none/ground_truth) or
    # "diffusion-policy" (the DP baseline on the same data and split)
    method: str = "motif"
    # method name in results.json and comparison reports ("" = the recipe name)
    label: str = ""
    # generate the demos the allocation needs into data.dataset_dir when missing
    # (data.source="demos")
    generate_demos: bool = True
    # demos generated per pair beyond data.full_demos (held-out validation episodes)
    demo_extra: int = 2
    # processes generating demos, and rendering their RGB copy for vision encoders (one pair
    # each at a time)
    demo_workers: int = 2
    # base demo seed (attempt i uses motif_rl.seeds.demo_seed(demo_seed, i))
    demo_seed: int = 0
    # evaluate the trained policy with `motif-rl eval` at the end
    eval: bool = True
    # "all", "few", "full" or "robot:Task,..." (pairs of data.allocation)
    eval_pairs: str = "all"
    # evaluation episodes per pair (the paper: 50)
    eval_episodes: int = 50
    # pairs evaluated in parallel processes
    eval_workers: int = 2
    # envs of a pair stepped together (> 1: ManiSkill's GPU sim, needs CUDA)
    eval_num_envs: int = 1
    # MP4 rollouts saved per pair
    eval_video: int = 0
    # base evaluation seed (episode seeds are >= 1,000,000)
    eval_seed: int = 0

    def __post_init__(self):
        _check(
            self.method in METHODS,
            f"run.method must be one of {', '.join(METHODS)}, got {self.method!r}",
        )
        _check(self.demo_extra >= 0, f"run.demo_extra must be >= 0, got {self.demo_extra}")
        _check(
            self.demo_workers >= 1 and self.eval_workers >= 1,
            "run.demo_workers and run.eval_workers must be >= 1",
        )
        _check(self.eval_num_envs >= 1, f"run.eval_num_envs must be >= 1, got {self.eval_num_envs}")
        _check(self.eval_episodes >= 1, f"run.eval_episodes must be >= 1, got {self.eval_episodes}")
        _check(
            0 <= self.eval_video <= self.eval_episodes,
            f"run.eval_video must be in [0, eval_episodes], got {self.eval_video}",
        )
        _check(
            self.demo_seed >= 0 and self.eval_seed >= 0,
            "run.demo_seed and run.eval_seed must be >= 0",
        )
