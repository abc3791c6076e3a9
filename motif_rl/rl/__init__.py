"""Residual RL: refine a frozen base actor on one (robot, task) pair with stable-baselines3.

- ``config``: ``ResidualConfig`` (+ SAC/PPO sections), the residual-rl recipe's defaults;
- ``spaces``: the flat observation layout and the alpha-scaled residual action;
- ``base``: the frozen base actor stepped with the env (chunk queue, phase);
- ``env``: ``ResidualEnv``, the gymnasium env SB3 trains in (one env, the CPU path);
- ``vec_env``: ``BatchedResidualVecEnv``, the SB3 VecEnv over one batched GPU-sim env (``num_envs > 1``);
- ``network``: ``ResidualMLP``, the deterministic residual as a plain module (exported from SB3);
- ``algorithms``: SB3 SAC/PPO with zero init and progressive exploration;
- ``actor``: ``ResidualActor`` (base + residual as one TorchRL actor), ``load_actor``, checkpoints;
- ``callbacks``, ``train``, ``report``: the run (eval before, train, eval after, report);
- ``cli``: ``motif-rl residual``.

See docs/residual.md.
"""

_LAZY = {
    "ResidualConfig": "motif_rl.rl.config",
    "ResidualEnv": "motif_rl.rl.env",
    "BatchedResidualVecEnv": "motif_rl.rl.vec_env",
    "ResidualActor": "motif_rl.rl.actor",
    "load_actor": "motif_rl.rl.actor",
    "save_residual": "motif_rl.rl.actor",
    "ResidualMLP": "motif_rl.rl.network",
    "residual_from_sb3": "motif_rl.rl.network",
    "make_model": "motif_rl.rl.algorithms",
    "train_residual": "motif_rl.rl.train",
}


def __getattr__(name):  # PEP 562: importing the package stays light
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'motif_rl.rl' has no attribute {name!r}")


__all__ = sorted(_LAZY)
