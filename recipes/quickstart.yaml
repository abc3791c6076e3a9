# The README's main job (`make demo`) on the embedded CPU default: small but real.
# Three robots x two tasks, one Few pair per robot (K = 3 shots), state observations, the cpu
# preset, 20 generated demos per Full pair, a short evaluation. Rerunning resumes where it stopped.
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
  full_demos: 20
  val_fraction: 0.1
tokenizer:
  train: {epochs: 4, batch_size: 64}    # ~330 steps on the ~5k training windows
predictor:
  train: {epochs: 4, batch_size: 64}    # ~330 steps
policy:
  train: {epochs: 18, batch_size: 64}   # ~1500 steps: BC needs many passes over few demos
run:
  demo_extra: 2
  demo_workers: 2
  eval_episodes: 10
  eval_workers: 2
  eval_video: 1
