config:
  batch_size: 64
  buffer_size: 50000
  critic_learning_rate: null
  env_kwargs: null
  fast: true
  gamma: 0.99
  gradient_steps: 2
  learning_rate: 0.001
  learning_starts: 5000
  n_envs: 1
  n_timesteps: 50000
  noise:
    mean: 0.0
    sigma: 0.1
    type: gaussian
  num_threads: 1
  optimize_memory_usage: false
  optimizer: adam
  policy: MlpPolicy
  policy_kwargs:
    final_layer_bound: 0.003
    init: paper
    net_arch:
    - 400
    - 300
    optimizer_kwargs: null
  replay_buffer_kwargs:
    timeout_as_terminal: false
  tau: 0.005
  train_freq: 1
provenance:
  code_version: 646122e
  command: /work/main/.venv/bin/python -m sb3_cheetah.train --algo ddpg --env HalfCheetah-v5
    --entry HalfCheetah-v5 -f sweeps/holdout/tuned/seed_2002 --seed 2002 --verbose
    0 --eval-freq 5000 --final-eval-episodes 10 -params num_threads:1
  final_mean_return: 3570.6978972999996
  final_returns:
  - 3683.838538
  - 3580.996122
  - 3212.066439
  - 3828.363409
  - 3570.5361
  - 3779.601528
  - 3378.95313
  - 3613.511647
  - 3333.370096
  - 3725.741964
  seed: 2002
  seeds_of_this_entry:
    2000: 4522.7
    2001: 3622.6
    2002: 3570.7
    2003: 1396.9
    2004: 3605.8
    2005: 2493.1
    2006: 2630.1
    2007: 2875.7
    2008: 3790.9
    2009: 4643.5
  setting: the tuned default (HalfCheetah-v5), the lower median of its 10 holdout
    seeds
