# The paper's Stage I protocol (MOTIF Table 7 left column + Table 8), meant for a GPU.
name: paper
seed: 0
device: auto
data:
  source: demos
  dataset_dir: data/demos
  shots: 5              # K (the protocol sweeps 1, 3, 5, 10, 50)
  full_demos: 50
  window_size: 32        # H_s
  action_horizon: 16     # H_a
  ktc: true
tokenizer:
  model:
    d_model: 256
    latent_dim: 256      # d_e
    num_tokens: 16       # M
    codebook_size: 128   # K
    encoder_layers: 4
    decoder_layers: 4
    num_heads: 8
    dropout: 0.1
    conv_kernels: [5, 3]
    conv_strides: [2, 1]
    local_neighborhood: 8
    discriminator_hidden: 256
  loss:
    beta: 0.25
    lambda_nce: 0.1
    lambda_adv: 0.1
  train:
    batch_size: 128
    epochs: 20
    lr: 1.0e-4
    weight_decay: 0.01
    warmup_ratio: 0.05
    grad_clip: 1.0
