# The quickstart with the paper's modality: what the policy sees is base + wrist RGB and the
# instruction, never the privileged object poses. Same pairs, split, K, demos, Stage I and
# evaluation seeds as `quickstart` (it reuses that recipe's demos and Stage I when both run under
# one --runs-dir), so the two are compared episode by episode (docs/recipes.md).
#   motif-rl run --recipe quickstart-rgb
# - demos: the state demos of `quickstart`; `motif-rl run` renders the episodes the split uses
#   (128 x 128 base + wrist cameras, the env specs' CameraSpec) into <runs>/_stages/render/<hash>.
# - Stage II context: a small CNN trained from scratch on both cameras (64 x 64 inputs) + the
#   packaged MiniLM sentence encoder (offline); no task-state encoder.
# - Stage III cross-attends only to those Stage II tokens (context: stage2); its own inputs are
#   the robot's proprioception (qpos, qvel) and the motifs.
# - evaluation: RGB observations (`eval --obs rgb`), the same seeds as `quickstart`.
base: quickstart
name: quickstart-rgb
predictor:
  encoders:
    state: false
    state_include_tcp: false
    vision: cnn
    cameras: [rgb_base, rgb_wrist]
    image_size: 64
    cnn_channels: 32
    language: minilm
policy:
  model: {context: stage2}
