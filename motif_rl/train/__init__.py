"""Training machinery shared by the three stages, and one readable loop per stage.

- ``checkpoint``: checkpoint directories (JSON + safetensors, no pickle, atomic writes);
- ``rng``: capture / restore every RNG for bit-exact resume;
- ``schedule``: linear warm-up + cosine decay;
- ``metrics``: TensorBoard + CSV logging;
- ``provenance``: git commit and versions for manifests;
- ``tokenizer``: the Stage I loop; ``cli``: ``motif-rl train ...`` / ``motif-rl analyze ...``.
"""
