"""Residual RL training: refine a frozen base actor on one (robot, task) pair with
stable-baselines3.

- ``mdp``: ``ResidualMDP``, the residual step over one TorchRL env of B rows (observation,
  residual action, reward, terminated / truncated), shared by both training envs;
- ``env``: ``ResidualEnv``, the gymnasium env of one CPU sim (``num_envs = 1``);
- ``vec_env``: ``BatchedResidualVecEnv``, the SB3 VecEnv over one batched GPU-sim env
  (``num_envs > 1``);
- ``noise_env``: ``NoiseEnv``, the chunk-level gymnasium env of noise-space steering
  (``action_space=noise``: the action is a flow base's initial noise, one step per chunk);
- ``export``: ``residual_from_sb3``, a trained SB3 actor as a ``ResidualMLP``;
- ``algorithms``: SB3 SAC/PPO with zero init and progressive exploration;
- ``callbacks``, ``train``, ``report``: the run (eval before, train, eval after, report);
- ``cli``: ``motif-rl residual``.

The refined policy itself (``ResidualActor``, its checkpoint and loader) is
``motif_rl.residual``; the config is ``motif_rl.config.residual``. See docs/residual.md.
"""

_LAZY = {
    "ResidualConfig": "motif_rl.config.residual",
    "ResidualMDP": "motif_rl.rl.mdp",
    "ResidualEnv": "motif_rl.rl.env",
    "BatchedResidualVecEnv": "motif_rl.rl.vec_env",
    "NoiseEnv": "motif_rl.rl.noise_env",
    "residual_from_sb3": "motif_rl.rl.export",
    "make_model": "motif_rl.rl.algorithms",
    "train_residual": "motif_rl.rl.train",
}


def __getattr__(name):  # PEP 562: importing the package stays light
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'motif_rl.rl' has no attribute {name!r}")


__all__ = sorted(_LAZY)
