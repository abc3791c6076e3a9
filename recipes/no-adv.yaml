# Ablation (paper Table 5, "w/o L_adv"): the sim-interleaved-cpu protocol with one change, Stage I
# without the embodiment-adversarial term. Every stage retrains (Stage I changed).
base: sim-interleaved-cpu
name: no-adv
tokenizer:
  loss:
    use_adv: false
