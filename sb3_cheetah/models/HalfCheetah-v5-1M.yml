config:
  batch_size: 256
  buffer_size: 1000000
  critic_learning_rate: null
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
  code_version: ee9cba8-dirty
  final_mean_return: 10968.637239
  final_returns:
  - 10904.720708
  - 11036.052171
  - 11183.365235
  - 10936.019702
  - 10875.329795
  - 10918.037539
  - 10930.82617
  - 10904.949811
  - 11061.922686
  - 10935.148573
  seed: 2
  seeds_of_this_entry:
    1: 10545.7
    2: 10968.6
    3: 9816.4
  setting: the HalfCheetah-v5-1M entry, the best of 3 seeds
  trained_by_code_versions:
  - 8a5c5b9 (started from its working tree, before it was committed)
  - 098dd3a (resumed)
