# Baseline: the state-based Diffusion Policy of Chi et al. as ManiSkill's baseline trains it
# (motif_rl.baselines: 1-D temporal U-Net with FiLM on 2 observations, 16 predicted / 8 executed
# actions, DDPM with 100 squared-cosine steps, EMA weights; docs/baselines.md), trained on the
# same data and split as sim-interleaved-cpu instead of Stages I-III and evaluated by the same
# evaluator. Its network/schedule is the cpu preset's `baseline_dp:` section; change it with a
# `baseline_dp:` section or baseline_dp.* overrides (baseline_dp.arch=transformer: the earlier
# transformer variant).
base: sim-interleaved-cpu
name: diffusion-policy
run:
  method: diffusion-policy
