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
predictor:   # paper Table 7 (middle column): frozen DINOv2 + T5 features, Perceiver resampler
  encoders: {vision: dinov2, vision_weights: facebook/dinov2-base, language: t5, language_weights: google-t5/t5-base, context_dim: 512}
  model: {dim: 512, depth: 6, heads: 8, dim_head: 64, num_latents: 16}
  train: {batch_size: 128, epochs: 30, lr: 1.0e-4}
policy:      # paper Table 7 (right column): 16-layer DiT, hidden 512, 8 heads, dropout 0.2
  model: {hidden_size: 512, num_layers: 16, num_heads: 8, dropout: 0.2}
  train: {batch_size: 64, epochs: 60, lr: 1.0e-4}
