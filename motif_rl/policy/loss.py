"""Stage III objective as a TorchRL loss module: ``loss_flow`` = L_3 (paper Eq. for L_3).

Reads a batch that already carries the frozen conditioning (CONTEXT_TOKENS, CONTEXT_MASK,
and MOTIF_Z_Q unless the policy is motif-free) next to the Stage III sample keys
(PROPRIO, ROBOT_ID, ACTION_CHUNK + masks). x_1 = ACTION_CHUNK (normalised data), x_0 ~ N(0, I).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.objectives import LossModule

from motif_rl import keys
from motif_rl.policy.flow import FlowMatching
from motif_rl.policy.model import MotifFlowPolicy


def _image(tensordict: TensorDictBase, camera: str) -> torch.Tensor:
    """The batch's ``camera`` images (B, H, W, 3), or a KeyError naming the fix."""
    if camera not in tensordict.keys():
        raise KeyError(
            f"the policy's image encoder reads {camera!r}, which the batch lacks: train on a "
            "dataset with rendered cameras (motif-rl demos render) or drop 'images' from "
            "policy.model.context"
        )
    return tensordict.get(camera)


class FlowPolicyLoss(LossModule):
    """``forward(batch) -> TensorDict(loss_flow, tau_mean)``; sum the ``loss_*`` entries to
    train."""

    @dataclass
    class _AcceptedKeys:
        action_chunk: str = keys.ACTION_CHUNK
        action_chunk_mask: str = keys.ACTION_CHUNK_MASK
        action_dim_mask: str = keys.ACTION_DIM_MASK
        proprio: str = keys.PROPRIO
        robot_id: str = keys.ROBOT_ID
        motif: str = keys.MOTIF_Z_Q
        context: str = keys.CONTEXT_TOKENS
        context_mask: str = keys.CONTEXT_MASK
        task_state: str = keys.TASK_STATE
        task_state_mask: str = keys.TASK_STATE_MASK
        tcp_pose: str = keys.TCP_POSE

    def __init__(self, policy: MotifFlowPolicy, flow: FlowMatching):
        super().__init__()
        self.policy, self.flow = policy, flow

    def _forward_value_estimator_keys(self, **kwargs) -> None:  # no value estimator here
        pass

    def forward(self, tensordict: TensorDictBase) -> TensorDict:
        k = self.tensor_keys
        x1 = tensordict.get(k.action_chunk)  # (B, H_a, A_max) data
        dim_mask = tensordict.get(k.action_dim_mask)
        x0 = torch.randn_like(x1) * dim_mask[:, None, :].to(x1.dtype)  # noise, zero in padded dims
        tau = self.flow.sample_tau(x1.shape[0], device=x1.device)
        x_tau = self.flow.interpolate(x0, x1, tau)
        motif = tensordict.get(k.motif) if self.policy.uses_motifs else None
        context, context_mask = tensordict.get(k.context), tensordict.get(k.context_mask, None)
        if self.policy.own_context:  # the policy's own task-state / image tokens (trained)
            state_keys = (k.task_state, k.task_state_mask, k.tcp_pose)
            state = [None] * len(state_keys)  # read (required) only by the task-state encoder
            if self.policy.observation is not None:
                state = [tensordict.get(key) for key in state_keys]
            images = [_image(tensordict, c) for c in self.policy.image_keys]
            context, context_mask = self.policy.policy_context(
                context, context_mask, *state, *images
            )
        v = self.policy(
            x_tau,
            tau,
            tensordict.get(k.proprio),
            tensordict.get(k.robot_id).reshape(-1),
            motif,
            context,
            context_mask,
        )
        loss = self.flow.loss(v, x0, x1, tensordict.get(k.action_chunk_mask), dim_mask)
        return TensorDict({"loss_flow": loss, "tau_mean": tau.mean().detach()}, batch_size=[])
