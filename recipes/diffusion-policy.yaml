# Baseline: the state-based Diffusion Policy (motif_rl.baselines; DDPM 100 steps, DDIM 10 at
# inference) trained on the same data and split as sim-interleaved-cpu instead of Stages I-III,
# evaluated by the same evaluator. Its network/schedule is the cpu preset's DP
# (cpu_dp_config); change it with a `baseline_dp:` section or baseline_dp.* overrides.
base: sim-interleaved-cpu
name: diffusion-policy
run:
  method: diffusion-policy
