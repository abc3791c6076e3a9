"""ManiSkill environments for every (robot, task) pair, as TorchRL envs.

Attributes load lazily: ``motif_rl.envs.spec`` (pure YAML) must stay importable without
importing ManiSkill (several seconds).
"""

from importlib import import_module

_EXPORTS = {
    "make_env": "motif_rl.envs.factory",
    "make_maniskill_env": "motif_rl.envs.factory",
    "ManiSkillWrapper": "motif_rl.envs.maniskill_env",
    "all_pairs": "motif_rl.envs.spec",
    "list_tasks": "motif_rl.envs.spec",
    "load_pair_spec": "motif_rl.envs.spec",
}

__all__ = list(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'motif_rl.envs' has no attribute {name!r}")
