"""predictor.encoders.image_size is checked against the vision encoder when the recipe loads."""

import pytest

from motif_rl.config import ConfigError, load_recipe
from motif_rl.config.predictor import EncoderConfig


def test_dinov2_refuses_a_size_that_is_not_a_multiple_of_14():
    with pytest.raises(
        ConfigError,
        match=r"vision=dinov2 needs predictor.encoders.image_size a multiple of 14 \(patch size\), "
        r"got 128: set predictor.encoders.image_size=126 or 140",
    ):
        load_recipe("paper", ["predictor.encoders.image_size=128"])
    with pytest.raises(ValueError, match="image_size=14 or 28"):
        EncoderConfig(vision="dinov2", image_size=20)
    with pytest.raises(ValueError, match=r"image_size=14\. Images are resized"):
        EncoderConfig(vision="dinov2", image_size=10)  # no multiple below: only 14


@pytest.mark.parametrize("size", [14, 28, 224, 518])
def test_dinov2_accepts_multiples_of_14(size):
    assert EncoderConfig(vision="dinov2", image_size=size).image_size == size


def test_cnn_keeps_its_multiple_of_8_and_names_the_fix():
    with pytest.raises(ValueError, match=r"vision=cnn.*multiple of 8 .*got 100: set .*=96 or 104"):
        EncoderConfig(vision="cnn", image_size=100)
    assert EncoderConfig(vision="cnn", image_size=64).image_size == 64


def test_size_is_not_checked_without_vision():
    # the state observation never resizes images: any image_size is left alone
    cfg = load_recipe("cpu", ["predictor.encoders.image_size=100"])
    assert cfg.predictor.encoders.vision == "none"
