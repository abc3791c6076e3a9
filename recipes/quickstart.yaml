# The README's main job (`make demo`) on the embedded CPU default: small but real.
# Three robots x two tasks, one Few pair per robot (K = 3 shots), state observations, the cpu
# preset, 40 generated demos per Full pair, a short evaluation. Rerunning resumes where it stopped.
# Schedules are set in epochs (the cosine decay spans them); max_steps is for smoke tests only.
base: cpu
name: quickstart
data:
  source: demos
  dataset_dir: runs/quickstart/demos
  allocation:
    panda: {PushCube: few, PullCube: full}
    xarm6: {PushCube: full, PullCube: few}
    widowxai: {PushCube: full, PullCube: few}
  shots: 3
  # 40, not 20: with 20 demos Stage III's held-out loss stopped falling after a quarter of
  # training (train 0.006, held-out 0.22: memorised). Twice the demos at half the epochs, same
  # steps: 51.7 -> 61.7 % on the same seeds (docs/recipes.md, "Measured: the quickstart").
  full_demos: 40
  val_fraction: 0.1
tokenizer:
  train: {epochs: 4, batch_size: 64}    # ~630 steps on the ~10k training windows
predictor:
  train: {epochs: 4, batch_size: 64}    # ~620 steps
policy:
  train: {epochs: 9, batch_size: 64}    # ~1400 steps
run:
  demo_extra: 2
  demo_workers: 2
  eval_episodes: 10
  eval_workers: 2
  eval_video: 1
