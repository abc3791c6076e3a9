"""Training machinery shared by the stages: one loop (``loop.fit``) and, per stage, a readable setup around it.

- ``checkpoint``: checkpoint directories (JSON + safetensors, no pickle, atomic writes);
- ``rng``: capture / restore every RNG for bit-exact resume;
- ``schedule``: linear warm-up + cosine decay;
- ``metrics``: TensorBoard + CSV logging;
- ``provenance``: git commit and versions for manifests;
- ``loop``: ``fit``, the training loop every stage runs (resume, step, log, validate, checkpoint, DDP);
- ``tokenizer``: Stage I's setup around it; ``cli``: ``motif-rl train ...`` / ``motif-rl analyze ...``.
"""
