"""The discriminator's width is a fact of the data: its classes are the allocation's robots."""

import dataclasses

import pytest
import torch

from motif_rl import keys
from motif_rl.config import TokenizerLossConfig, load_recipe
from motif_rl.config.tokenizer import allocated_robots, discriminator_classes
from motif_rl.embodiment import robot_index
from motif_rl.tokenizer.discriminator import EmbodimentDiscriminator
from motif_rl.tokenizer.loss import MotifTokenizerLoss
from motif_rl.tokenizer.model import MotifTokenizer

from .conftest import tiny_model_config, window_batch

TWO = {
    "widowxai": {"PushCube": "full"},
    "panda": {"PushCube": "few"},
    "xarm6": {"PushCube": "none"},
}


def test_classes_are_the_allocated_robots_in_table_order():
    cfg = load_recipe("cpu")
    assert discriminator_classes(cfg.tokenizer.model, cfg.data.allocation) == [
        "panda",
        "xarm6",
        "widowxai",
    ]
    assert allocated_robots(TWO) == ["panda", "widowxai"]  # xarm6 trains on nothing


def test_an_explicit_width_that_disagrees_with_the_data_is_an_error():
    model = tiny_model_config(num_embodiments=3)
    with pytest.raises(ValueError, match=r"num_embodiments=3, but data.allocation trains on 2"):
        discriminator_classes(model, TWO)
    assert discriminator_classes(tiny_model_config(num_embodiments=2), TWO) == ["panda", "widowxai"]
    with pytest.raises(ValueError, match="trains on no robot"):
        discriminator_classes(model, {"panda": {"PushCube": "none"}})


def test_loss_maps_robot_ids_to_classes_by_name():
    cfg = tiny_model_config(num_embodiments=2)
    loss = MotifTokenizerLoss(
        MotifTokenizer(cfg, 32),
        EmbodimentDiscriminator.from_config(cfg),
        TokenizerLossConfig(),
        ["panda", "widowxai"],
    )
    rid = torch.tensor([robot_index("widowxai"), robot_index("panda")])
    assert loss.classes(rid).tolist() == [1, 0]  # widowxai is id 2 here but class 1
    batch = window_batch(B=4)
    batch[keys.ROBOT_ID] = torch.tensor([0, 2, 2, 0])
    assert torch.isfinite(loss(batch)["loss_adv"])  # id 2 no longer overflows 2 classes
    batch[keys.ROBOT_ID] = torch.tensor([0, 1, 2, 0])
    with pytest.raises(ValueError, match=r"robot\(s\) xarm6 reached the embodiment discriminator"):
        loss(batch)


def test_train_tokenizer_checks_the_width_before_reading_data(tmp_path):
    from motif_rl.train.tokenizer import train_tokenizer

    cfg = load_recipe("cpu")
    cfg = dataclasses.replace(
        cfg,
        data=dataclasses.replace(cfg.data, source="demos", dataset_dir=str(tmp_path / "absent")),
        tokenizer=dataclasses.replace(
            cfg.tokenizer, model=dataclasses.replace(cfg.tokenizer.model, num_embodiments=4)
        ),
    )
    with pytest.raises(ValueError, match="num_embodiments=4, but data.allocation trains on 3"):
        train_tokenizer(cfg, tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists()
