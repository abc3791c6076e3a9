"""The residual on a real (tiny, 2-step) MOTIF Stage III actor: chunk phase, exact zero residual,
collector."""

import numpy as np
import pytest
import torch
from torchrl.collectors import Collector
from torchrl.envs import InitTracker, TransformedEnv
from torchrl.envs.utils import ExplorationType

from motif_rl import keys
from tests.policy.tiny_stages import (  # tiny sizes of every stage
    POLICY,
    PREDICTOR,
    TOKENIZER,
    tiny_stage_data,
)

pytestmark = pytest.mark.sim

ROBOT, TASK = "widowxai", "PushCube"


@pytest.fixture(scope="module")
def motif_policy(tmp_path_factory):
    from motif_rl.config import load_recipe
    from motif_rl.policy.conditioning import load_conditioning
    from motif_rl.train.policy import train_policy
    from motif_rl.train.predictor import train_predictor
    from motif_rl.train.tokenizer import train_tokenizer

    root = tmp_path_factory.mktemp("motif")
    with tiny_stage_data(root) as data:
        tok = train_tokenizer(load_recipe("cpu", data + TOKENIZER), root / "tok", progress=False)
        cfg = load_recipe("cpu", data + TOKENIZER + PREDICTOR)
        pcfg = cfg.predictor
        pred = train_predictor(cfg, pcfg, root / "pred", tokenizer_checkpoint=tok, progress=False)
        cfg = load_recipe("cpu", data + TOKENIZER + POLICY)
        pcfg = cfg.policy
        yield str(train_policy(cfg, pcfg, load_conditioning(pred), root / "policy", progress=False))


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
