"""The residual on a real (tiny, 2-step) MOTIF Stage III actor: chunk phase, exact zero residual,
collector."""

import os

import numpy as np
import pytest
import torch
from torchrl.collectors import Collector
from torchrl.envs import InitTracker, TransformedEnv
from torchrl.envs.utils import ExplorationType

from motif_rl import keys

pytestmark = pytest.mark.sim

ROBOT, TASK = "widowxai", "PushCube"
# Tiny sizes of every stage (as tests/policy/test_pipeline.py), so the pipeline trains in seconds.
ALLOC = (
    "{panda: {PushCube: few, PickCube: full}, xarm6: {PushCube: full, PickCube: full}, "
    "widowxai: {PushCube: full, PickCube: few}}"
)
TOKENIZER = [
    "tokenizer.model.d_model=16",
    "tokenizer.model.latent_dim=8",
    "tokenizer.model.encoder_layers=1",
    "tokenizer.model.decoder_layers=1",
    "tokenizer.model.num_heads=2",
    "tokenizer.model.codebook_size=16",
    "tokenizer.model.discriminator_hidden=16",
    "tokenizer.train.batch_size=8",
    "tokenizer.train.max_steps=2",
]
PREDICTOR = [
    "predictor.model.dim=16",
    "predictor.model.depth=1",
    "predictor.model.heads=2",
    "predictor.model.dim_head=8",
    "predictor.encoders.context_dim=16",
    "predictor.encoders.state_hidden=16",
    "predictor.encoders.fixed_dim=8",
    "predictor.train.batch_size=8",
    "predictor.train.max_steps=2",
    "predictor.eval_windows=16",
]
POLICY = [
    "policy.model.hidden_size=16",
    "policy.model.num_layers=1",
    "policy.model.num_heads=2",
    "policy.model.projector_hidden=16",
    "policy.model.time_frequency_dim=16",
    "policy.train.batch_size=8",
    "policy.train.max_steps=2",
    "policy.train.val_batches=1",
]


@pytest.fixture(scope="module")
def motif_policy(tmp_path_factory):
    from motif_rl.config import load_recipe
    from motif_rl.data.synthetic import write_synthetic_dataset
    from motif_rl.policy.conditioning import load_conditioning
    from motif_rl.train.policy import train_policy
    from motif_rl.train.predictor import train_predictor
    from motif_rl.train.tokenizer import train_tokenizer

    root = tmp_path_factory.mktemp("motif")
    saved = {k: os.environ.get(k) for k in ("MOTIF_DATA_CACHE", "MOTIF_HOME")}
    os.environ["MOTIF_DATA_CACHE"], os.environ["MOTIF_HOME"] = (
        str(root / "cache"),
        str(root / "home"),
    )
    try:
        syn = write_synthetic_dataset(
            root / "syn",
            tasks=["PushCube", "PickCube"],
            episodes_per_pair=4,
            min_steps=30,
            max_steps=40,
            seed=0,
        )
        data = [
            "data.source=demos",
            f"data.dataset_dir={syn}",
            f"data.allocation={ALLOC}",
            "data.shots=1",
            "data.full_demos=3",
            "data.val_fraction=0.25",
        ]
        tok = train_tokenizer(load_recipe("cpu", data + TOKENIZER), root / "tok", progress=False)
        cfg = load_recipe("cpu", data + TOKENIZER + PREDICTOR)
        pcfg = cfg.predictor
        pred = train_predictor(cfg, pcfg, root / "pred", tokenizer_checkpoint=tok, progress=False)
        cfg = load_recipe("cpu", data + TOKENIZER + POLICY)
        pcfg = cfg.policy
        yield str(train_policy(cfg, pcfg, load_conditioning(pred), root / "policy", progress=False))
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _collect(env_seed, actor, frames=20):
    from motif_rl.envs import make_env

    env = TransformedEnv(make_env(ROBOT, TASK, seed=env_seed), InitTracker())
    collector = Collector(
        env,
        actor,
        frames_per_batch=frames,
        total_frames=frames,
        exploration_type=ExplorationType.DETERMINISTIC,
    )
    try:
        return next(iter(collector))
    finally:
        collector.shutdown()


def test_residual_env_and_actor_on_a_motif_base(motif_policy, tmp_path):
    from motif_rl.config.residual import ResidualConfig, SACSection
    from motif_rl.eval.policies import load_policy
    from motif_rl.residual.actor import save_residual
    from motif_rl.rl.algorithms import make_model
    from motif_rl.rl.env import ResidualEnv
    from motif_rl.rl.export import residual_from_sb3

    env = ResidualEnv(ROBOT, TASK, motif_policy, alpha=0.1)
    try:
        interval = env.base.replan_interval
        assert env.layout.phase and interval > 1
        obs, _ = env.reset(seed=0)
        phases = [float(obs[-1])]
        for _ in range(interval + 1):
            proposed = env.base_action.copy()
            obs, *_ = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
            assert np.array_equal(env.last_action, proposed)
            phases.append(float(obs[-1]))
        assert phases == pytest.approx(
            [i / interval for i in range(interval)] + [0.0, 1 / interval]
        )
        # a zero-initialised residual, saved and reloaded as the refined policy
        model = make_model(ResidualConfig(sac=SACSection(net_arch=[16], buffer_size=10)), env)
        ckpt = save_residual(
            tmp_path / "ckpt",
            residual=residual_from_sb3(model),
            action_map=env.residual_action,
            layout=env.layout,
            config={},
            manifest={
                "robot": ROBOT,
                "task": TASK,
                "base_policy": motif_policy,
                "algo": "sac",
                "step": 0,
            },
        )
    finally:
        env.close()
    refined = _collect(3, load_policy(str(ckpt), ROBOT, None))
    plain = _collect(3, load_policy(motif_policy, ROBOT, None))
    assert torch.equal(refined[keys.ACTION], refined[keys.BASE_ACTION])
    assert torch.equal(
        refined[keys.ACTION], plain[keys.ACTION]
    )  # start = the base policy, chunk queue and all
