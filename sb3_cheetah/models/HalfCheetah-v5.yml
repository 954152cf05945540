config:
  batch_size: 32
  buffer_size: 50000
  critic_learning_rate: lin_0.002833790310523676
  env_kwargs: {}
  fast: true
  gamma: 0.99
  gradient_steps: 4
  learning_rate: lin_0.00015963785939882458
  learning_starts: 5000
  n_envs: 1
  n_timesteps: 50000
  noise:
    decay_period: 50000
    mean: 0.0
    sigma_max: 0.052461683612986525
    sigma_min: 0.0
    type: adaptive-gaussian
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
  tau: 0.0015596463611928116
  train_freq: 1
provenance:
  code_version: 57891c5
  command: "/work/main/.venv/bin/python -m sb3_cheetah.train --algo ddpg --env HalfCheetah-v5\
    \ --entry HalfCheetah-v5-paper -f sweeps/holdout/trial-45/seed_4000 --seed 4000\
    \ --verbose 0 --eval-freq 5000 --final-eval-episodes 10 -params num_threads:1\
    \ buffer_size:50000 learning_starts:5000 batch_size:32 gradient_steps:4 learning_rate:lin_0.00015963785939882458\
    \ critic_learning_rate:lin_0.002833790310523676 tau:0.0015596463611928116 gamma:0.99\
    \ noise:{decay_period: 50000, mean: 0.0, sigma_max: 0.052461683612986525, sigma_min:\
    \ 0.0,\n  type: adaptive-gaussian} policy_kwargs:{init: paper, net_arch: [400,\
    \ 300]}"
  final_mean_return: 3886.8653233000005
  final_returns:
  - 3733.121659
  - 4471.829436
  - 4097.929139
  - 4302.866741
  - 4447.955292
  - 3759.740668
  - 4118.821715
  - 4237.463982
  - 1399.126727
  - 4299.797874
  seed: 4000
  seeds_of_this_entry:
    4000: 3886.9
    4001: 3320.4
    4002: 1916.0
    4003: 3523.1
    4004: 4858.5
    4005: 4290.8
    4006: 4788.4
    4007: 3614.6
    4008: 4371.9
    4009: 5125.2
  setting: the tuned default (HalfCheetah-v5), the lower median of its 10 holdout
    seeds
  trained_by_code_versions:
  - d44692c
