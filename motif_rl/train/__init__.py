"""Training: one loop every stage runs, and one readable file per stage around it.

- ``setup``: ``open_stage`` (threads, DDP context, checkpoint folder) and ``StageRun.optimize``
  (AdamW + warm-up/cosine);
- ``loop``: ``fit``, the loop (resume, step, NaN guard, log, validate, checkpoint, DDP);
- ``resume``: the checked latest checkpoint and its optimiser/scheduler/RNG state;
- ``schedule``: linear warm-up + cosine decay; ``metrics``: TensorBoard + CSV logging;
  ``provenance``: git commit and versions for manifests;
- ``tokenizer``, ``predictor``, ``policy``, ``diffusion_policy``: the four stages;
- ``command`` / ``cli``: ``motif-rl train <stage>`` and ``motif-rl analyze tokenizer``.
"""
