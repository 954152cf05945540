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
    layer_norm: critic
    net_arch:
    - 400
    - 300
    optimizer_kwargs: null
  replay_buffer_kwargs:
    timeout_as_terminal: false
  tau: 0.0015596463611928116
  train_freq: 1
provenance:
  code_version: 6159c68
  command: 'python -m sb3_cheetah.train --algo ddpg --env HalfCheetah-v5
    --entry HalfCheetah-v5-paper -f sweeps/holdout/trial-47/seed_6005 --seed
    6005 --verbose 0 --eval-freq 5000 --final-eval-episodes 10 -params num_threads:1
    buffer_size:50000 learning_starts:5000 batch_size:32 gradient_steps:4 learning_rate:lin_0.00015963785939882458
    critic_learning_rate:lin_0.002833790310523676 tau:0.0015596463611928116 gamma:0.99
    noise:{decay_period: 50000, mean: 0.0, sigma_max: 0.052461683612986525, sigma_min:
    0.0, type: adaptive-gaussian} policy_kwargs:{init: paper, layer_norm: critic,
    net_arch: [400, 300]}'
  final_mean_return: 4087.9153206
  final_returns:
  - 4028.434849
  - 4127.817641
  - 4180.493307
  - 4060.263443
  - 4163.66655
  - 3987.990398
  - 4096.910247
  - 4132.488615
  - 4050.943935
  - 4050.144221
  seed: 6005
  seeds_of_this_entry:
    6000: 5157.1
    6001: 4220.9
    6002: 5164.7
    6003: 4093.3
    6004: 2993.7
    6005: 4087.9
    6006: 2513.9
    6007: 5004.8
    6008: 3504.4
    6009: 3907.6
    7000: 3866.6
    7001: 2627.3
    7002: 4365.2
    7003: 4670.8
    7004: 2975.3
    7005: 5798.3
    7006: 4550.7
    7007: 4141.8
    7008: 4004.8
    7009: 3389.4
  setting: the earlier tuned default (HalfCheetah-v5-layernorm), the lower median of
    its 20 holdout seeds
  trained_by_code_versions:
  - da160ce
