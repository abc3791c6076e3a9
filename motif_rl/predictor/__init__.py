"""Stage II: the multimodal motif predictor (paper §4.2).

- ``model``: ``MotifPredictor`` (context -> Perceiver resampler -> z-hat);
- ``modules``: TensorDict wrappers and the deployed chain ``make_motif_inference``;
- ``loss``: ``MotifPredictorLoss`` (L2 against the frozen Stage I z_e);
- ``metrics``: held-out MSE and code accuracy, Full vs Few pairs;
- ``pretrained``: ``load_predictor``.

Context encoders live in ``motif_rl.encoders``; the config in ``motif_rl.config.predictor``; the
training loop in ``motif_rl.train.predictor``; its window source in ``motif_rl.data.sources``.
See docs/predictor.md.
"""
