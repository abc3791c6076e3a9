# Ablation (paper Table 5, "w/o L_nce"): the sim-interleaved-cpu protocol with one change, Stage I
# without the progress-aware alignment term. Every stage retrains (Stage I changed).
base: sim-interleaved-cpu
name: no-nce
tokenizer:
  loss:
    use_nce: false
