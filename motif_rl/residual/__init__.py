"""The refined policy of residual RL: a frozen base actor plus a learned, bounded residual.

- ``spaces``: ``ObservationLayout`` (the flat observation) and ``ResidualAction`` (the
  alpha-scaled residual added to the base action);
- ``base``: the frozen base actor (``BaseActor``) and its chunk phase;
- ``network``: ``ResidualMLP``, the deterministic residual as a plain module;
- ``actor``: ``ResidualActor`` (base + residual as one TorchRL actor), its checkpoint
  (``save_residual``) and ``load_residual_actor`` (which also loads a noise-space one);
- ``noise``: noise-space steering: ``NoiseAction`` (the policy's output -> a chunk's initial
  flow noise) and ``NoiseSteeredActor`` (the noise policy + the steered flow base).

Training (the envs, SB3, the run) is ``motif_rl.rl``; see docs/residual.md.
"""
