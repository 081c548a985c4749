# PPO hyperparameters for the LSDiff environments, in rl-zoo3's format (one entry per env id).
# Read by train.py (agents.training.train) and by rl-zoo3 itself:
#   python -m rl_zoo3.train --algo ppo --env LSDiffCorner-v0 --gym-packages lsdiff_env --num-threads 1 \
#       --conf-file agents/hyperparams/ppo.yml
# Write normalize and policy_kwargs as YAML mappings (train.py does not eval strings).
# n_steps * n_envs steps per rollout; batch_size must divide it.
LSDiffCorner-v0: &lsdiff
  n_envs: 16
  n_timesteps: !!float 3e6
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: true}
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: lin_3e-4
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: {net_arch: [64, 64], log_std_init: -0.5}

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
