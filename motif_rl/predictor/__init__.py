"""Stage II: the multimodal motif predictor (paper §4.2).

- ``config``: ``EncoderConfig``, ``PerceiverConfig``, ``PredictorStageConfig``, ``PRESETS``;
- ``recipe``: ``load_predictor_recipe(name, overrides)``;
- ``model``: ``MotifPredictor`` (context -> Perceiver resampler -> z-hat);
- ``modules``: TensorDict wrappers and the deployed chain ``make_motif_inference``;
- ``loss``: ``MotifPredictorLoss`` (L2 against the frozen Stage I z_e);
- ``metrics``: held-out MSE and code accuracy, Full vs Few pairs;
- ``data``: Stage II window sources; ``train``: the loop; ``pretrained``: ``load_predictor``;
- ``cli``: the ``motif-rl train predictor`` handler.

Context encoders live in ``motif_rl.encoders``. See docs/predictor.md.
"""
