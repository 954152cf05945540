config:
  batch_size: 128
  buffer_size: 50000
  critic_learning_rate: null
  env_kwargs: {}
  fast: true
  gamma: 0.99
  gradient_steps: 2
  learning_rate: 0.001
  learning_starts: 5000
  n_envs: 1
  n_steps: 1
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
  policy_delay: 1
  policy_kwargs:
    batch_norm: true
    final_layer_bound: 0.003
    init: paper
    layer_norm: none
    net_arch:
      pi:
      - 400
      - 300
      qf:
      - 400
      - 300
    optimizer_kwargs:
      betas:
      - 0.5
      - 0.999
  replay_buffer_kwargs:
    timeout_as_terminal: false
  reset_interval: 0
  target_networks: false
  tau: 0.0015596463611928116
  train_freq: 1
provenance:
  code_version: 4d8064f
  command: python -m sb3_cheetah.train --algo ddpg --env HalfCheetah-v5 --entry HalfCheetah-v5-crossq
    -f sweeps/holdout/HalfCheetah-v5-crossq/seed_9005 --seed 9005 --verbose 0 --eval-freq
    5000 --final-eval-episodes 10 -params num_threads:1
  cpu:
  - capability: AVX2
    family_model: 25/1
    model_name: AMD EPYC
  final_mean_return: 5935.1135086
  final_returns:
  - 5854.371991
  - 5846.538793
  - 5952.420091
  - 5994.051889
  - 5941.583263
  - 5916.472629
  - 5883.288987
  - 6008.588448
  - 5966.059497
  - 5987.759498
  seed: 9005
  seeds_of_this_entry:
    9000: 4299.5
    9001: 6442.5
    9002: 5935.8
    9003: -599.8
    9004: 7441.4
    9005: 5935.1
    9006: 6684.4
    9007: 2686.9
    9008: 6490.0
    9009: 3941.8
  setting: the entry HalfCheetah-v5-crossq, the lower median of its 10 holdout seeds
  trained_by_code_versions:
  - f4092ca
