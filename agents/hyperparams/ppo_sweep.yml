# A Ray Tune sweep of PPO on LSDiffCorner-v0 (agents/sweep.py, docs/cluster.md):
#   python train.py --sweep agents/hyperparams/ppo_sweep.yml --samples 16 --out runs/sweep
#   python train.py --sweep agents/hyperparams/ppo_sweep.yml --samples 16 --out runs/sweep \
#       --address HEAD:6379                       # on a running Ray cluster
#   python train.py --sweep agents/hyperparams/ppo_sweep.yml --resume runs/sweep
# Every trial is one train.py run: the env_id entry of `config` (an rl-zoo3 file), then
# `hyperparams`, then the values sampled from `search_space` (rl-zoo3's names, checked
# against the algorithm's arguments). The best trial ends up in runs/sweep/best_trial:
#   lsdiff-bench --controllers state_machine,sb3:runs/sweep/best_trial
algo: ppo
env_id: LSDiffCorner-v0
config: ppo.yml               # relative to this file: agents/hyperparams/ppo.yml
timesteps: 1000000            # per trial (ASHA's max_t)
seed: 0
hyperparams:                  # fixed overrides of the base entry
  n_envs: 8
  batch_size: 256             # divides n_steps x n_envs for every n_steps below
  learning_rate: 3.0e-4       # (the base's lin_3e-4 is replaced by the sampled value)
search_space:                 # one distribution each: uniform, loguniform, quniform,
  learning_rate:              # qloguniform, randint, lograndint, qrandint: [low, high(, q)];
    loguniform: [1.0e-5, 1.0e-3]   # choice, grid_search: [values]
  n_steps:
    choice: [128, 256, 512]
  gamma:
    choice: [0.99, 0.995, 0.999]
  ent_coef:
    uniform: [0.0, 0.01]
eval_freq: 50000              # every evaluation is a Tune report and checkpoint
eval_episodes: 8
n_eval_envs: 4
cpus_per_trial: 1             # CPUs of a trial: its numba and torch threads too
max_failures: 3               # a failed trial resumes from its last checkpoint
scheduler:                    # ASHA on mean_score (the benchmark's), rungs in steps
  grace_period: 200000
  reduction_factor: 3
