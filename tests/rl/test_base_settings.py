"""``base_test_time``: the residual's base policy rolled out with test-time settings (motif-rl
eval's KEY=VALUE words), checked before any work, in every base load, part of a resume's
identity, recorded in the refined policy's manifest and report.json, and re-applied when the
refined actor re-loads its base."""

import json

import numpy as np
import pytest
import torch
from torchrl.data import Categorical, Composite

from motif_rl import keys
from motif_rl.checkpoint import load_checkpoint
from motif_rl.cli import main
from motif_rl.config.overrides import ConfigError, apply_overrides
from motif_rl.config.residual import ResidualConfig, SACSection
from motif_rl.embodiment import robot_index
from motif_rl.envs.spec import MAX_TASK_ENTITIES, instruction_index, list_tasks
from motif_rl.residual.actor import load_residual_actor
from motif_rl.rl.base_settings import resolve_base_settings, split_base_words
from motif_rl.rl.train import ResumeError, prepare_run_dir
from tests.rl.fake_batched_env import FakeBatchedPairEnv

ROBOT, TASK = "widowxai", "PushCube"
STEPS = "policy.actor.n_action_steps"


def _ckpt(path, manifest, config=None):
    """A checkpoint folder as the settings check reads it (manifest + config, no weights)."""
    path.mkdir(parents=True)
    (path / "model.safetensors").write_bytes(b"")
    (path / "manifest.json").write_text(json.dumps(manifest))
    (path / "config.json").write_text(json.dumps(config if config is not None else {}))
    return str(path)


@pytest.fixture
def folders(tmp_path):
    policy = {"stage": "policy", "shapes": {"action_horizon": 16}}
    return {
        "policy": _ckpt(tmp_path / "policy", policy, {"policy": {}}),
        "residual": _ckpt(tmp_path / "res", {"stage": "residual", "base_policy": "hold"}),
    }


def test_policy_words_of_the_command_line_are_the_bases_settings():
    words = ["alpha=0.2", f"{STEPS}=12", "sac.gamma=0.8", "policy.flow.integrator=rk4"]
    assert split_base_words(words) == (
        ["alpha=0.2", "sac.gamma=0.8"],
        [f"{STEPS}=12", "policy.flow.integrator=rk4"],
    )
    cfg = apply_overrides(ResidualConfig(), [f"base_test_time=[{STEPS}=12]"])
    assert cfg.base_test_time == [f"{STEPS}=12"]  # the field itself, as any override
    with pytest.raises(ConfigError, match=r"'policy.actor.n_action_steps' is not a KEY=VALUE word"):
        apply_overrides(ResidualConfig(), [f"base_test_time=[{STEPS}]"])


def test_settings_are_typed_and_checked_against_the_base_checkpoint(folders):
    cfg = ResidualConfig(
        policy=folders["policy"], base_test_time=["policy.flow.integrator=rk4", f"{STEPS}=12"]
    )
    assert resolve_base_settings(cfg) == {STEPS: 12, "policy.flow.integrator": "rk4"}
    assert resolve_base_settings(ResidualConfig(policy=folders["policy"])) == {}


@pytest.mark.parametrize(
    "spec, words, message",
    [
        ("policy", [f"{STEPS}=17"], r"n_action_steps=17 is out of range: .*\[1, H_a=16\]"),
        ("policy", [f"{STEPS}=0"], r"n_action_steps=0 is out of range"),
        (
            "policy",
            ["policy.model.hidden_size=8"],
            r"policy.model.hidden_size is not a test-time setting .*allowed keys: .*"
            r"policy.actor.n_action_steps",
        ),
        ("policy", [f"{STEPS}=8", f"{STEPS}=12"], r"given twice \(8 and 12\)"),
        ("hold", [f"{STEPS}=12"], r"--policy hold is a built-in policy: drop them"),
        ("residual", [f"{STEPS}=12"], r"is a residual checkpoint"),
    ],
)
def test_a_bad_setting_or_a_base_that_takes_none_is_refused(folders, spec, words, message):
    cfg = ResidualConfig(policy=folders.get(spec, spec), base_test_time=words)
    with pytest.raises(ConfigError, match="^base_test_time: .*" + message):
        resolve_base_settings(cfg)


def test_the_command_refuses_a_bad_setting_before_writing_anything(folders, tmp_path, capsys):
    out = tmp_path / "run"
    for policy, word, message in (
        (folders["policy"], f"{STEPS}=17", "out of range"),
        ("hold", f"{STEPS}=12", "--policy hold is a built-in policy"),
    ):
        argv = ["residual", "--policy", policy, "--robot", ROBOT, "--task", TASK]
        assert main([*argv, "--out", str(out), "alpha=0.1", word]) == 1
        err = capsys.readouterr().err
        assert err.startswith("error: base_test_time: ") and message in err, err
        assert len(err.strip().splitlines()) == 1 and not out.exists()


def test_a_resume_with_other_base_settings_is_refused_and_changes_nothing(folders, tmp_path):
    def cfg(*words):
        return ResidualConfig(
            policy=folders["policy"], robot=ROBOT, task=TASK, base_test_time=list(words)
        )

    prepare_run_dir(cfg(f"{STEPS}=12"), tmp_path, resume=False)
    before = (tmp_path / "residual_run.json").read_text()
    for other, shown in (((), "{}"), ((f"{STEPS}=8",), "{'policy.actor.n_action_steps': 8}")):
        with pytest.raises(
            ResumeError,
            match=r"different pair/base/algorithm/num_envs \(base_test_time: "
            r"\{'policy.actor.n_action_steps': 12\} in the run, " + shown + " asked\\)",
        ):
            prepare_run_dir(cfg(*other), tmp_path, resume=True)
        assert (tmp_path / "residual_run.json").read_text() == before
    paths, _ = prepare_run_dir(cfg(f"{STEPS}= 12"), tmp_path, resume=True)  # the same setting
    assert paths.root == tmp_path


class _PairEnvWithIds(FakeBatchedPairEnv):
    """The fake batched env with the id and mask keys a MOTIF actor reads (as ManiSkillWrapper)."""

    def __init__(self, lengths):
        super().__init__(lengths)
        N = self.batch_size[0]
        self._ids = {
            keys.ROBOT_ID: torch.full((N,), robot_index(ROBOT)),
            keys.TASK_ID: torch.full((N,), list_tasks().index(TASK)),
            keys.INSTRUCTION_ID: torch.full((N,), instruction_index(TASK)),
        }
        mask = torch.zeros(N, MAX_TASK_ENTITIES, dtype=torch.bool)
        mask[:, : len(self.pair_spec.entities)] = True
        self._ids[keys.TASK_STATE_MASK] = mask
        specs = {k: Categorical(len(list_tasks()) + 8, (N,), dtype=torch.int64) for k in self._ids}
        specs[keys.TASK_STATE_MASK] = Categorical(2, (N, MAX_TASK_ENTITIES), dtype=torch.bool)
        self.observation_spec = Composite({**self.observation_spec, **specs}, shape=(N,))

    def _obs(self, success):
        return super()._obs(success).update({k: v.clone() for k, v in self._ids.items()})


def test_the_run_rolls_the_base_out_with_its_settings_and_the_refined_actor_reloads_them(
    policy_ckpt, monkeypatch, tmp_path
):
    """On a real tiny MOTIF policy (tests/conftest.py), trained on widowxai among others."""
    import motif_rl.eval.runner as runner
    import motif_rl.rl.train as train
    import motif_rl.rl.vec_env as vec_env
    from motif_rl.eval.policies import load_policy

    motif_base = str(policy_ckpt)
    trained = load_checkpoint(motif_base).config["policy"]["actor"]["n_action_steps"]
    steps = 3 if trained != 3 else 5  # so the setting is a change
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)  # num_envs=2: the fake env
    built = []

    class OnTheFakeEnv(vec_env.BatchedResidualVecEnv):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **{**kwargs, "env": _PairEnvWithIds([7, 7])})
            built.append(self)

    monkeypatch.setattr(vec_env, "BatchedResidualVecEnv", OnTheFakeEnv)
    requests = []
    monkeypatch.setattr(
        runner, "run_evaluation", lambda r, progress=True: requests.append(r) or {"pairs": {}}
    )
    cfg = ResidualConfig(
        policy=motif_base,
        robot=ROBOT,
        task=TASK,
        base_test_time=[f"{STEPS}={steps}"],
        num_envs=2,
        steps=16,
        eval_episodes=1,
        progress_bar=False,
        checkpoint_every=16,
        progressive_steps=0,
        sac=SACSection(learning_starts=4, batch_size=4, buffer_size=64, net_arch=[8]),
    )
    settings = {STEPS: steps}
    # the training env's base re-plans every `steps` env steps: the chunk phase shows it
    venv = train.make_vec_env(cfg, settings)
    try:
        assert built[0].base.replan_interval == steps
        obs = venv.reset()
        phases = [float(obs[0, -1])]
        for _ in range(steps):
            phases.append(float(venv.step(np.zeros((2, built[0].layout.action_dim)))[0][0, -1]))
    finally:
        venv.close()
    assert phases == pytest.approx([i / steps for i in range(steps)] + [0.0])
    report = train.train_residual(cfg, tmp_path)
    assert built[1].base.replan_interval == steps
    # the "before" evaluation rolls the base out with them; the refined policy takes none
    before, after = requests
    assert (before.policy, before.test_time) == (motif_base, settings)
    assert after.policy == report["policy_checkpoint"] and after.test_time == {}
    # recorded: manifest, report.json
    ckpt = load_checkpoint(report["policy_checkpoint"])
    assert ckpt.manifest["base_test_time"] == settings
    assert json.loads((tmp_path / "report.json").read_text())["base_test_time"] == settings
    assert f"with {STEPS}={steps}" in (tmp_path / "report.md").read_text()
    # the refined actor re-loads its base with them
    asked = []

    def load_base(spec, robot, test_time):
        asked.append(test_time)
        return load_policy(spec, robot, None, test_time)

    refined = load_residual_actor(report["policy_checkpoint"], ROBOT, load_base=load_base)
    assert asked == [settings] and refined.chunker.replan_interval == steps


def test_every_cpu_worker_env_gets_the_settings(folders, monkeypatch):
    import motif_rl.rl.train as train

    class Built(Exception):
        pass

    seen = []

    def spy(robot, task, policy, alpha, reward, ignore_terminations, base_test_time):
        seen.append((policy, base_test_time))
        raise Built  # what the worker env was asked for is all this test needs

    monkeypatch.setattr(train, "_make_residual_env", spy)
    cfg = ResidualConfig(
        policy=folders["policy"], robot=ROBOT, task=TASK, base_test_time=[f"{STEPS}=12"]
    )
    with pytest.raises(Built):
        train.make_vec_env(cfg, {STEPS: 12})
    assert seen == [(folders["policy"], {STEPS: 12})]


def test_the_command_hands_the_policy_words_to_the_run(folders, monkeypatch, capsys):
    import motif_rl.rl.train as train

    seen = []

    def spy(cfg, out, resume=False):
        seen.append(cfg)
        raise train.ResumeError("stop here")

    monkeypatch.setattr(train, "train_residual", spy)
    argv = ["residual", "--policy", folders["policy"], "--robot", ROBOT, "--task", TASK]
    assert main([*argv, f"{STEPS}=12", "alpha=0.1", "policy.flow.integrator=rk4"]) == 1
    assert "stop here" in capsys.readouterr().err
    cfg = seen[0]
    assert cfg.alpha == 0.1 and resolve_base_settings(cfg) == {
        STEPS: 12,
        "policy.flow.integrator": "rk4",
    }
    # given both ways: the words join the field's (two values: refused by the run's check)
    assert main([*argv, f"base_test_time=[{STEPS}=8]", f"{STEPS}=12"]) == 1
    assert seen[1].base_test_time == [f"{STEPS}=8", f"{STEPS}=12"]
    with pytest.raises(ConfigError, match=r"n_action_steps is given twice \(8 and 12\)"):
        resolve_base_settings(seen[1])
