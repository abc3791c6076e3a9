# The interleaved few-shot protocol of sim-interleaved-cpu with the paper's sizes (Table 7/8):
# the `paper` preset's networks and schedules, and its Stage II context = frozen DINOv2
# (base + wrist cameras) + frozen T5 (the instruction), as in the paper. Meant for a GPU.
# Images: the demos are recorded state-only; `motif-rl run` renders the episodes the split
# uses into <runs>/_stages/render/<hash> (replaying the stored env states) and evaluates with
# RGB observations. The weights come from the hub ids in recipes/presets/paper.yaml
# (predictor.encoders.vision_weights / language_weights; a local save_pretrained folder works too).
#   motif-rl run --recipe sim-interleaved-paper [data.shots=K]
base: paper
name: sim-interleaved-paper
data:
  source: demos
  dataset_dir: data/demos   # the same state demos as sim-interleaved-cpu (18 x 55)
  shots: 5                  # K
  full_demos: 50
  val_fraction: 0.1
run:
  demo_extra: 5
  demo_workers: 2
  eval_episodes: 50
  eval_workers: 2
  eval_video: 1
