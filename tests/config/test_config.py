import dataclasses
import typing

import pytest

from motif_rl.config import (
    ConfigError,
    DataConfig,
    DiffusionPolicyConfig,
    RecipeConfig,
    ResidualConfig,
    TrainConfig,
    apply_overrides,
    from_dict,
    list_recipes,
    load_recipe,
    to_dict,
    valid_keys,
)


def test_paper_preset_has_the_paper_sizes():
    cfg = load_recipe("paper")
    m, loss, t = cfg.tokenizer.model, cfg.tokenizer.loss, cfg.tokenizer.train
    assert (
        cfg.data.window_size == 32
        and m.num_tokens == 16
        and m.d_model == 256
        and m.latent_dim == 256
    )
    assert (
        m.codebook_size == 128
        and (m.encoder_layers, m.decoder_layers) == (4, 4)
        and m.num_heads == 8
    )
    assert (
        m.dropout == 0.1
        and m.conv_kernels == [5, 3]
        and m.conv_strides == [2, 1]
        and m.local_neighborhood == 8
    )
    assert (loss.beta, loss.lambda_nce, loss.lambda_adv) == (0.25, 0.1, 0.1)
    assert (t.batch_size, t.epochs, t.lr, t.weight_decay, t.warmup_ratio, t.grad_clip) == (
        128,
        20,
        1e-4,
        0.01,
        0.05,
        1.0,
    )


def test_cpu_preset_shrinks_sizes_not_structure():
    cpu, paper = load_recipe("cpu"), load_recipe("paper")
    a, b = cpu.tokenizer.model, paper.tokenizer.model
    assert a.d_model < b.d_model and a.encoder_layers < b.encoder_layers
    for name in (
        "num_tokens",
        "codebook_size",
        "conv_kernels",
        "conv_strides",
        "local_neighborhood",
        "pose_dim",
    ):
        assert getattr(a, name) == getattr(b, name), name
    assert cpu.data.window_size == paper.data.window_size
    assert cpu.tokenizer.loss == paper.tokenizer.loss
    assert {"cpu", "paper"} <= set(list_recipes())


def test_every_field_of_every_section_has_help():
    from motif_rl.config.help import field_help

    seen, todo = set(), [RecipeConfig, DiffusionPolicyConfig, ResidualConfig]
    while todo:
        cls = todo.pop()
        if cls in seen:
            continue
        seen.add(cls)
        hints = typing.get_type_hints(cls)
        for name, text in field_help(cls).items():
            assert text, f"{cls.__name__}.{name} has no help comment"
            if dataclasses.is_dataclass(hints[name]):
                todo.append(hints[name])
    assert len(seen) >= 15  # every section was visited


def test_field_help_reads_the_comment_above_the_field():
    from motif_rl.config.help import field_help

    assert field_help(TrainConfig)["batch_size"] == "windows per optimiser step"
    assert "cuda when available" in field_help(RecipeConfig)["device"]


def test_overrides_are_type_checked():
    cfg = load_recipe(
        "cpu",
        [
            "tokenizer.train.epochs=3",
            "tokenizer.train.lr=1e-4",
            "tokenizer.loss.use_adv=false",
            "tokenizer.model.conv_kernels=[5, 3]",
            "data.allocation.panda.PushCube=full",
        ],
    )
    assert cfg.tokenizer.train.epochs == 3 and cfg.tokenizer.train.lr == 1e-4
    assert cfg.tokenizer.loss.use_adv is False
    assert cfg.data.allocation["panda"]["PushCube"] == "full"
    with pytest.raises(ConfigError, match="expects an integer"):
        load_recipe("cpu", ["tokenizer.train.epochs=2.5"])
    with pytest.raises(ConfigError, match="true/false"):
        load_recipe("cpu", ["tokenizer.loss.use_nce=maybe"])
    with pytest.raises(ConfigError, match="expects a number"):
        load_recipe("cpu", ["tokenizer.train.lr=fast"])


def test_unknown_keys_list_the_valid_ones():
    with pytest.raises(
        ConfigError, match=r"unknown config key 'tokenizer.train.epoch'.*tokenizer.train.epochs"
    ):
        load_recipe("cpu", ["tokenizer.train.epoch=3"])
    with pytest.raises(ConfigError, match="valid keys"):
        from_dict(RecipeConfig, {"tokenizer": {"modle": {}}})
    with pytest.raises(ConfigError, match="key=value"):
        load_recipe("cpu", ["tokenizer.train.epochs"])
    with pytest.raises(ConfigError, match="is a section"):
        load_recipe("cpu", ["tokenizer.train=3"])
    with pytest.raises(ConfigError, match="no recipe named"):
        load_recipe("no-such-recipe")


def test_validation_messages():
    with pytest.raises(ConfigError, match="num_tokens=12.*16 tokens"):
        load_recipe("cpu", ["tokenizer.model.num_tokens=12"])
    with pytest.raises(ConfigError, match="divisible"):
        load_recipe("cpu", ["tokenizer.model.num_heads=5"])
    with pytest.raises(ConfigError, match="'full', 'few' or 'none'"):
        load_recipe("cpu", ["data.allocation.panda.PushCube=some"])
    with pytest.raises(ValueError, match="batch_size"):
        TrainConfig(batch_size=1)
    with pytest.raises(ValueError, match="source"):
        DataConfig(source="web")


def test_round_trip_and_keys():
    cfg = load_recipe("cpu", ["seed=7"])
    again = from_dict(RecipeConfig, to_dict(cfg))
    assert again == cfg and again.seed == 7
    assert "tokenizer.model.d_model" in valid_keys(RecipeConfig)
    assert apply_overrides(cfg, []) == cfg


def test_recipe_base_chain(tmp_path, monkeypatch):
    (tmp_path / "presets").mkdir()
    (tmp_path / "presets" / "a.yaml").write_text(
        "tokenizer:\n  model:\n    d_model: 32\n    num_heads: 4\n"
    )
    (tmp_path / "b.yaml").write_text("base: a\nseed: 3\ntokenizer:\n  train:\n    epochs: 2\n")
    (tmp_path / "loop.yaml").write_text("base: loop\n")
    monkeypatch.setenv("MOTIF_RECIPES_DIR", str(tmp_path))
    cfg = load_recipe("b")
    assert (
        cfg.name == "b"
        and cfg.seed == 3
        and cfg.tokenizer.model.d_model == 32
        and cfg.tokenizer.train.epochs == 2
    )
    with pytest.raises(ConfigError, match="loops"):
        load_recipe("loop")


def test_yaml_syntax_errors_are_config_errors_with_the_line(tmp_path, monkeypatch):
    (tmp_path / "bad.yaml").write_text("seed: 3\ntokenizer:\n  train: [1, 2\n")
    monkeypatch.setenv("MOTIF_RECIPES_DIR", str(tmp_path))
    with pytest.raises(ConfigError, match=r"bad.yaml: YAML syntax error at line \d+, column \d+"):
        load_recipe("bad")


def test_an_override_that_is_not_yaml_is_a_config_error():
    with pytest.raises(ConfigError, match=r"tokenizer.train.betas=\[0.9,0.99: not valid YAML"):
        load_recipe("cpu", ["tokenizer.train.betas=[0.9,0.99"])


def test_a_mapping_override_without_spaces_is_read_as_meant():
    cfg = load_recipe("cpu", ["data.allocation={panda:{PushCube:full}}"])
    assert cfg.data.allocation == {"panda": {"PushCube": "full"}}


def test_a_per_robot_n_action_steps_table_is_checked():
    from motif_rl.config import load_recipe
    from motif_rl.config.policy import ActorConfig

    actor = ActorConfig(n_action_steps=12, n_action_steps_by_robot={"widowxai": 16})
    assert (actor.steps_for("widowxai"), actor.steps_for("panda")) == (16, 12)
    with pytest.raises(ValueError, match="n_action_steps_by_robot.panda must be an integer >= 1"):
        ActorConfig(n_action_steps_by_robot={"panda": 0})
    with pytest.raises(ValueError, match="unknown robot 'pandaa'; registered robots: panda"):
        ActorConfig(n_action_steps_by_robot={"pandaa": 4})
    # longer than the chunk the policy predicts: refused when the recipe is read, not at eval
    with pytest.raises(ValueError, match=r"n_action_steps_by_robot.xarm6=20 exceeds .*\[1, 16\]"):
        load_recipe("sim-interleaved-cpu", ["policy.actor.n_action_steps_by_robot={xarm6: 20}"])
