# The paper's structure at CPU size: same H_s, M, K, conv stack, neighbourhood and losses;
# narrower and shallower networks. Trains Stage I in minutes on two cores.
base: paper
name: cpu
device: cpu
tokenizer:
  model:
    d_model: 64
    latent_dim: 64
    encoder_layers: 2
    decoder_layers: 2
    num_heads: 4
    discriminator_hidden: 64
    dropout: 0.0        # dropout's RNG (bernoulli) took 31% of a CPU step at d=64; the model is small
  train:
    epochs: 4           # ~1700 steps on the 18 x 50 synthetic set (55k windows): the 10-minute CPU budget
    lr: 1.0e-3          # small models on few steps need a larger peak lr than the paper's 1e-4
    num_threads: 1      # on 2 shared cores, 2 torch threads ran 5-10x slower per step than 1
predictor:
  encoders:
    state: true
    # Without the gripper's pose the pre-grasp task state is the same at every step, so the
    # phase is unobservable (held-out loss_pred 8.0 vs 4.7 with it, docs/predictor.md).
    state_include_tcp: true
    state_hidden: 64
    vision: none
    language: fixed
    fixed_dim: 32
    context_dim: 64
  model: {dim: 64, depth: 2, heads: 4, dim_head: 16}
  train: {epochs: 6, lr: 1.0e-3, num_threads: 1}
policy:
  # dropout 0: at this size dropout's RNG took 170 of 650 ms of a batch-64 CPU step (docs/policy.md).
  # context: state - the policy trains its own task-state encoder instead of cross-attending only
  # to the frozen Stage II tokens: single-task panda/PickCube 0 -> 58 %, xarm6/StackCube 0 -> 18 %,
  # widowxai/PullCube 76 -> 68 % (not significant), quickstart 20.0 -> 41.7 % on the same seeds
  # (docs/results.md).
  model: {hidden_size: 128, num_layers: 4, num_heads: 4, dropout: 0.0, projector_hidden: 128, time_frequency_dim: 128, context: state}
  # pair_balance 0.5: (robot, task) pairs drawn ~ sqrt(their episodes), so a Few pair is not 1 %
  # of the windows: quickstart Transfer 33.3 -> 56.7 % on the same seeds, Global 41.7 -> 51.7 %
  # (docs/results.md, ablation ladder).
  train: {batch_size: 64, epochs: 4, lr: 1.0e-3, num_threads: 1, pair_balance: 0.5}
baseline_dp:
  # the Diffusion Policy baseline at the same CPU size as Stage III (run.method=diffusion-policy)
  hidden_size: 128
  num_layers: 4
  num_heads: 4
  dropout: 0.0
  train: {batch_size: 64, epochs: 4, lr: 1.0e-3, num_threads: 1}
