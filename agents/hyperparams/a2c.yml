# A2C hyperparameters for the LSDiff environments, in rl-zoo3's format (one entry per env id).
# Read by train.py --algo a2c (agents.training.train) and by rl-zoo3 itself:
#   python -m rl_zoo3.train --algo a2c --env LSDiffCorner-v0 --gym-packages lsdiff_env \
#       --conf-file agents/hyperparams/a2c.yml
# Write normalize and policy_kwargs as YAML mappings (train.py does not eval strings).
# The 1-D clutch command acts every 10 ms and an episode lasts 3-8 s (300-750 steps), so
# the horizon follows PPO's (ppo.yml): gamma 0.995 (about 2 s), GAE lambda 0.95. A2C makes
# one update per rollout of n_steps * n_envs = 256 steps (16 steps, 0.16 s, per lane),
# stable-baselines3's RMSprop as in rl-zoo3's continuous-control entries, the same
# 64-64 network and initial exploration as PPO.
LSDiffCorner-v0: &lsdiff
  n_envs: 16
  n_timesteps: !!float 3e6
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: true}
  n_steps: 16
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: lin_7e-4
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  use_rms_prop: true
  normalize_advantage: false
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
