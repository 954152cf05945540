config:
  actor_average: 0.0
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
      - 512
      - 512
    optimizer_kwargs:
      betas:
      - 0.5
      - 0.999
    pre_tanh_penalty: 0.001
  replay_buffer_kwargs:
    timeout_as_terminal: false
  reset_interval: 0
  target_networks: false
  tau: 0.0015596463611928116
  train_freq: 1
provenance:
  code_version: d3831da
  command: python -m sb3_cheetah.train --algo ddpg --env HalfCheetah-v5 --entry HalfCheetah-v5-crossq-delay3-wide
    -f sweeps/holdout/HalfCheetah-v5-crossq-delay3-wide/seed_9207 --seed 9207 --verbose
    0 --eval-freq 5000 --final-eval-episodes 10 -params num_threads:1
  cpu:
  - capability: AVX512
    family_model: 26/2
    model_name: AMD EPYC
  final_mean_return: 5919.3309234
  final_returns:
  - 5796.469526
  - 6078.532084
  - 5815.662701
  - 6031.780263
  - 6150.696353
  - 5996.800027
  - 5819.857861
  - 5876.368709
  - 5799.336262
  - 5827.805448
  seed: 9207
  seeds_of_this_entry:
    9200: 6583.4
    9201: 5865.4
    9202: 6333.9
    9203: 4850.3
    9204: 5774.7
    9205: 5592.0
    9206: 6195.3
    9207: 5919.3
    9208: 6856.4
    9209: 6831.0
  setting: the default (HalfCheetah-v5, the setting of HalfCheetah-v5-crossq-delay3-wide),
    the lower median of its third round's 10 holdout seeds
  trained_by_code_versions:
  - d3831da
