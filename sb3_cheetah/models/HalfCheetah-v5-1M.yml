config:
  batch_size: 128
  buffer_size: 1000000
  critic_learning_rate: null
  env_kwargs: {}
  fast: true
  gamma: 0.99
  gradient_steps: 1
  learning_rate: 0.0003
  learning_starts: 25000
  n_envs: 1
  n_timesteps: 1000000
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
    init: torch
    net_arch:
    - 256
    - 256
    optimizer_kwargs: null
  replay_buffer_kwargs:
    timeout_as_terminal: false
  tau: 0.005
  train_freq: 1
provenance:
  code_version: 41ac2f1
  final_mean_return: 10965.0300449
  final_returns:
  - 10889.889141
  - 11040.753182
  - 10934.185701
  - 11074.688867
  - 11027.161294
  - 11089.507807
  - 10846.324383
  - 10891.669565
  - 10875.907669
  - 10980.21284
  seed: 1
  seeds_of_this_entry:
    1: 10965.0
    2: 10955.6
    3: 9842.6
  setting: the HalfCheetah-v5-1M entry, the best of 3 seeds
  trained_by_code_versions:
  - f74c13c
