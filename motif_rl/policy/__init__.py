"""Stage III: the motif-conditioned flow-matching DiT policy and its deployed TorchRL actor.

- ``flow``: the flow-matching objective and integrators (no network inside);
- ``projectors``: embodiment-specific state/action encoders and action decoders;
- ``model``: ``MotifFlowPolicy`` (projectors + shared motif encoder + DiT trunk);
- ``loss``: ``FlowPolicyLoss`` -> ``loss_flow``;
- ``conditioning``: the frozen Stage II context + motif chain (predicted / ground_truth / none);
- ``modules`` / ``actor``: TensorDict wrappers and ``load_actor(ckpt_dir, robot)``;
- ``oracle``: the gt-motif upper bound (motifs from an expert-reference trajectory);
- ``rollout_settings``: the test-time settings a checkpoint may be rolled out with (no retraining).

Its config is ``motif_rl.config.policy``; its training loop ``motif_rl.train.policy``.

See docs/policy.md.
"""

_LAZY = {
    "load_actor": "motif_rl.policy.actor",
    "make_actor": "motif_rl.policy.actor",
    "with_init_tracker": "motif_rl.policy.actor",
    "MotifFlowPolicy": "motif_rl.policy.model",
    "PolicyShapes": "motif_rl.policy.model",
    "FlowMatching": "motif_rl.policy.flow",
    "FlowPolicyLoss": "motif_rl.policy.loss",
    "PolicyStageConfig": "motif_rl.config.policy",
    "Conditioning": "motif_rl.policy.conditioning",
    "load_conditioning": "motif_rl.policy.conditioning",
}


def __getattr__(name):  # PEP 562: importing the package stays light
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'motif_rl.policy' has no attribute {name!r}")


__all__ = sorted(_LAZY)
