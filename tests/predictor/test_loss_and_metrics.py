import pytest
import torch
from tensordict import TensorDict

from motif_rl import keys
from motif_rl.config.predictor import EncoderConfig, PerceiverConfig
from motif_rl.encoders import build_context_encoder
from motif_rl.predictor.loss import MotifPredictorLoss
from motif_rl.predictor.metrics import _group_metrics, pair_kind_table
from motif_rl.predictor.model import MotifPredictor


def _parts(seed=0):
    from motif_rl.config import TokenizerModelConfig
    from motif_rl.tokenizer.model import MotifTokenizer

    torch.manual_seed(seed)
    tok = MotifTokenizer(
        TokenizerModelConfig(
            d_model=16,
            latent_dim=8,
            encoder_layers=1,
            decoder_layers=1,
            num_heads=2,
            codebook_size=16,
            dropout=0.1,
        ),
        32,
    )
    ctx = build_context_encoder(
        EncoderConfig(
            state=True,
            vision="none",
            language="fixed",
            fixed_dim=8,
            context_dim=16,
            state_hidden=16,
        )
    )
    pred = MotifPredictor(PerceiverConfig(dim=16, depth=1, heads=2, dim_head=8), 16, 8)
    return ctx, pred, tok


def _batch(B=6):
    g = torch.Generator().manual_seed(1)
    return TensorDict(
        {
            keys.TASK_STATE: torch.randn(B, 3, 7, generator=g),
            keys.TASK_STATE_MASK: torch.ones(B, 3, dtype=torch.bool),
            keys.INSTRUCTION_ID: torch.arange(B) % 6,
            keys.POSE_WINDOW: torch.randn(B, 32, 9, generator=g),
            keys.WINDOW_PROGRESS: torch.linspace(0, 1, 32).expand(B, 32),
            keys.WINDOW_MASK: torch.ones(B, 32, dtype=torch.bool),
        },
        [B],
    )


def test_loss_is_the_papers_l2_and_only_stage2_gets_gradients():
    ctx, pred, tok = _parts()
    loss_module = MotifPredictorLoss(ctx, pred, tok).train()
    assert not tok.training  # Stage I stays in eval mode (dropout off) under .train()
    batch = _batch()
    out = loss_module(batch)
    assert keys.MOTIF_PRED not in batch.keys()  # the caller's batch is not written to
    z = tok.encode(batch[keys.POSE_WINDOW], batch[keys.WINDOW_PROGRESS], batch[keys.WINDOW_MASK])
    z_hat = loss_module.last_batch[keys.MOTIF_PRED]
    manual = torch.stack(
        [((z_hat[:, m] - z[:, m]) ** 2).sum(-1) for m in range(16)], 1
    ).mean()  # 1/M sum_m ||.||^2, batch mean
    torch.testing.assert_close(out["loss_pred"], manual)
    out["loss_pred"].backward()
    assert all(p.grad is None for p in tok.parameters())
    assert pred.resampler.latents.grad is not None and ctx.parts["state"].slot.grad is not None


def test_mismatched_sizes_are_rejected():
    ctx, _, tok = _parts()
    with pytest.raises(ValueError, match="d_e=4"):
        MotifPredictorLoss(
            ctx, MotifPredictor(PerceiverConfig(dim=16, depth=1, heads=2, dim_head=8), 16, 4), tok
        )


def test_pair_kind_table_follows_the_allocation():
    from motif_rl.data.split import paper_allocation
    from motif_rl.embodiment import robot_index
    from motif_rl.envs.spec import list_tasks

    table, kinds = pair_kind_table(paper_allocation())
    t = list_tasks()
    assert kinds[table[robot_index("panda"), t.index("PushCube")]] == "few"
    assert kinds[table[robot_index("widowxai"), t.index("StackCube")]] == "few"
    assert kinds[table[robot_index("xarm6"), t.index("PickCube")]] == "full"
    assert int((table == 1).sum()) == 6 and int((table == 0).sum()) == 12
    table, kinds = pair_kind_table({"panda": {"PushCube": "full"}})
    assert int((table == 2).sum()) == table.numel() - 1


def test_group_metrics_count_hits_and_the_majority_reference():
    sq = torch.zeros(4, 2, 3)
    sq[0] = 1.0
    codes = torch.tensor([[1, 2], [1, 2], [1, 3], [0, 2]])
    hit = torch.tensor([[True, True], [True, False], [False, False], [True, True]])
    m = _group_metrics(sq, hit, codes)
    assert m["loss_pred"] == pytest.approx(
        3 * 1.0 / 4
    )  # window 0: 1/M sum_m 3 = 3; mean over 4 windows
    assert m["mse"] == pytest.approx(6 / 24)
    assert m["code_accuracy"] == pytest.approx(5 / 8)
    assert m["majority_code_accuracy"] == pytest.approx(
        6 / 8
    )  # slot 0 majority 1 (3/4), slot 1 majority 2 (3/4)
