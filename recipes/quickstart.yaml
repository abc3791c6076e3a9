# The README's main job (`make demo`) on the embedded CPU default: small but real.
# Three robots x two tasks, one Few pair per robot, state observations, the cpu preset,
# a handful of generated demos, a short evaluation. Rerunning resumes where it stopped.
base: cpu
name: quickstart
data:
  source: demos
  dataset_dir: runs/quickstart/demos
  allocation:
    panda: {PushCube: few, PickCube: full}
    xarm6: {PushCube: full, PickCube: few}
    widowxai: {PushCube: full, PickCube: few}
  shots: 2
  full_demos: 6
  val_fraction: 0.2
tokenizer:
  train: {epochs: 30, max_steps: 300, batch_size: 64}
predictor:
  train: {epochs: 30, max_steps: 300, batch_size: 64}
policy:
  train: {epochs: 60, max_steps: 800, batch_size: 64}
run:
  demo_extra: 2
  demo_workers: 2
  eval_episodes: 5
  eval_workers: 2
  eval_video: 1
