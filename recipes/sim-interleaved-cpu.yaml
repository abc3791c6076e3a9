# The paper's interleaved few-shot protocol (§5.1) at CPU size: 18 (robot, task) pairs with the
# Table 2a allocation (two Few tasks per robot), 50 demos per Full pair, K demos per Few pair,
# state observations (the paper uses images + language), the cpu preset, 50 evaluation
# episodes per pair. K is data.shots: `motif-rl run --recipe sim-interleaved-cpu data.shots=1`
# or `motif-rl sweep --recipes sim-interleaved-cpu --shots 1,3,5,10,50`.
# The baselines (no-motif, diffusion-policy, gt-motif) and ablations (no-ktc, no-nce, no-adv) are
# `base: sim-interleaved-cpu` with one change each; at the same K they reuse this run's stages
# whose inputs they share (<runs>/_stages, docs/recipes.md).
base: cpu
name: sim-interleaved-cpu
data:
  source: demos
  dataset_dir: data/demos   # 18 x 55 demos are generated here when missing (18 x 50 took 11 min 48 s on 2 cores)
  shots: 5                  # K
  full_demos: 50
  val_fraction: 0.1         # 5 held-out episodes per Full pair (the demo_extra below), K/10 per Few pair
run:
  demo_extra: 5
  demo_workers: 2
  eval_episodes: 50
  eval_workers: 2
  eval_video: 1
