"""ManiSkill environments for every (robot, task) pair, as TorchRL envs."""

from motif_rl.envs.factory import make_env, make_maniskill_env
from motif_rl.envs.maniskill_env import ManiSkillWrapper
from motif_rl.envs.spec import all_pairs, list_tasks, load_pair_spec

__all__ = ["ManiSkillWrapper", "all_pairs", "list_tasks", "load_pair_spec", "make_env", "make_maniskill_env"]
