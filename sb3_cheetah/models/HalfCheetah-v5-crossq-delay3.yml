config:
  batch_size: 256
  buffer_size: 50000
  critic_learning_rate: null
  env_kwargs: {}
  fast: true
  gamma: 0.99
  gradient_steps: 1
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
  policy_delay: 3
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
    pre_tanh_penalty: 0.0
  replay_buffer_kwargs:
    timeout_as_terminal: false
  reset_interval: 0
  target_networks: false
  tau: 0.0015596463611928116
  train_freq: 1
provenance:
  code_version: 0d34cfc
  command: python -m sb3_cheetah.train --algo ddpg --env HalfCheetah-v5 --entry HalfCheetah-v5-crossq-delay3
    -f sweeps/holdout/HalfCheetah-v5-crossq-delay3/seed_9101 --seed 9101 --verbose
    0 --eval-freq 5000 --final-eval-episodes 10 -params num_threads:1
  cpu:
  - capability: AVX512
    family_model: 26/2
    model_name: AMD EPYC
  final_mean_return: 5345.917966499999
  final_returns:
  - 5337.433894
  - 5378.526954
  - 5334.66361
  - 5353.364411
  - 5420.69141
  - 5295.877106
  - 5077.967429
  - 5408.353537
  - 5390.027363
  - 5462.273951
  seed: 9101
  seeds_of_this_entry:
    9100: 7227.7
    9101: 5345.9
    9102: 6120.7
    9103: 1606.2
    9104: 5135.3
    9105: 6012.7
    9106: 6173.6
    9107: -599.6
    9108: 4699.7
    9109: 6187.8
  setting: the entry HalfCheetah-v5-crossq-delay3, the lower median of its 10 holdout
    seeds
  trained_by_code_versions:
  - 0d34cfc
