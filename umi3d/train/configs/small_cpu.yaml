# A policy that trains on one CPU core in minutes (measured in services/policy/README.md: 7 min for the
# 3000 steps): 64×64 encoder input (package with image.out_hw: [64, 64], or the encoder resizes 224×224
# frames), a 4-stage ResNet of width 16, a 32-64-128 U-Net (a 64-128-256 one costs 1.4× per step and
# follows the motion worse for the same minutes). UMI's layout, pose representation, rot6d and DDIM
# 50/16. Three changes to UMI's recipe, all measured on a twin dataset (16 episodes, 3954 frames):
#  - the U-Net regresses the clean chunk (prediction_type: sample, Diffusion Policy's other choice): with
#    UMI's epsilon, 400 steps leave denoised chunks 3× further off than not moving at all;
#  - rotations are range-normalised like positions (rotation_normalizer: range): a wrist that turns ~1°
#    per chunk leaves rot6d near the identity, where UMI's identity normaliser makes the loss blind to it
#    (denoised rotations 1.3° off vs 0.7° for not moving);
#  - no hue jitter: its HSV round trip costs a third of the encoder's training step on a CPU.
layout: {obs_horizon: 2, action_horizon: 16, down_sample_steps: 1}
encoder: {name: resnet_tiny, pretrained: false, input_hw: [64, 64], color_jitter: [0.3, 0.4, 0.5, 0.0]}
unet: {down_dims: [32, 64, 128], kernel_size: 5, n_groups: 8, step_embed_dim: 64}
diffusion: {prediction_type: sample}
rotation_normalizer: range
batch_size: 32
epochs: 1000
max_steps: 3000
lr: 1.0e-3
warmup_steps: 50
val_ratio: 0.1
val_every_steps: 500
val_batches: 4
val_action_samples: 16
log_every_steps: 20
checkpoint_every_steps: 500
cache_images: true
