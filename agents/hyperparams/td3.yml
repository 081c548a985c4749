# TD3 hyperparameters for the LSDiff environments, in rl-zoo3's format (one entry per env id).
# Read by train.py --algo td3 (agents.training.train) and by rl-zoo3 itself:
#   python -m rl_zoo3.train --algo td3 --env LSDiffCorner-v0 --gym-packages lsdiff_env \
#       --conf-file agents/hyperparams/td3.yml
# Write normalize and policy_kwargs as YAML mappings (train.py does not eval strings).
# The 1-D clutch command acts every 10 ms and an episode lasts 3-8 s (300-750 steps):
# - gamma 0.99 (a 1 s horizon), tau 0.005, replay buffer, warm-up, batch and update
#   schedule as sac.yml: buffer_size 300000, learning_starts 10000, batch_size 256,
#   train_freq 1 with gradient_steps 1 (one update per step of the n_envs lanes).
# - exploration: Gaussian action noise of std 0.1 (rl-zoo3's noise_type / noise_std; a
#   tenth of the action range [-1, 1], i.e. 5 % of the clutch's maximum force) on each
#   lane; target policy smoothing noise 0.2 clipped at 0.5, the actor and targets updated
#   every second critic update (policy_delay 2): the TD3 paper's values.
# - learning rate 1e-3 (stable-baselines3's TD3 default), two 256-unit layers.
# - observations normalised (VecNormalize; the replay buffer stores raw ones), rewards not.
# Checkpoints hold the replay buffer too: train.py --resume continues with it.
LSDiffCorner-v0: &lsdiff
  n_envs: 16
  n_timesteps: !!float 2e6
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: false}
  buffer_size: 300000
  learning_starts: 10000
  batch_size: 256
  train_freq: 1
  gradient_steps: 1
  gamma: 0.99
  tau: 0.005
  learning_rate: !!float 1e-3
  noise_type: normal
  noise_std: 0.1
  policy_delay: 2
  target_policy_noise: 0.2
  target_noise_clip: 0.5
  policy_kwargs: {net_arch: [256, 256]}

LSDiffCornerExit-v0: *lsdiff
LSDiffHairpin-v0: *lsdiff
LSDiffF1Corner-v0: *lsdiff
LSDiffWetCorner-v0: *lsdiff
LSDiffSplitExit-v0: *lsdiff
LSDiffChicane-v0: *lsdiff
LSDiffLiftOff-v0: *lsdiff
LSDiffLowGripPatch-v0: *lsdiff
LSDiffPowerOversteer-v0: *lsdiff
LSDiffPowerSplit-v0: *lsdiff
LSDiffPowerChicane-v0: *lsdiff
LSDiffPowerLiftOff-v0: *lsdiff
