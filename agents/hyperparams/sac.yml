# SAC hyperparameters for the LSDiff environments, in rl-zoo3's format (one entry per env id).
# Read by train.py --algo sac (agents.training.train) and by rl-zoo3 itself:
#   python -m rl_zoo3.train --algo sac --env LSDiffCorner-v0 --gym-packages lsdiff_env \
#       --conf-file agents/hyperparams/sac.yml
# Write normalize and policy_kwargs as YAML mappings (train.py does not eval strings).
# The 1-D clutch command acts every 10 ms and an episode lasts 3-8 s (300-750 steps):
# - gamma 0.99: a 1 s horizon (100 steps), which the dense speed and progress terms of the
#   reward fill; tau 0.005 (soft target updates), entropy coefficient and target learned
#   (ent_coef auto, target entropy -1 for one action dimension).
# - buffer_size 300000 transitions: 3,000 s of driving, some 550 episodes;
#   learning_starts 10000 (about 20 episodes of uniform random actions first).
# - train_freq 1 with gradient_steps 1: one update of batch_size 256 after every step of
#   the n_envs lanes, i.e. one update per 16 transitions (the simulator is cheap, so wall
#   time, not samples, is what counts; raise gradient_steps for more updates per sample).
# - observations normalised (VecNormalize; the replay buffer stores raw ones and normalises
#   each batch with the current statistics), rewards not (SAC's entropy scale is absolute).
# - two 256-unit layers for actor and critics (stable-baselines3's SAC default).
# Checkpoints hold the replay buffer too (checkpoints/step_N/replay_buffer.pkl, ~60 MB at
# this size): train.py --resume continues with it.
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
  learning_rate: !!float 3e-4
  ent_coef: auto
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
