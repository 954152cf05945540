config:
  batch_size: 32
  buffer_size: 10000
  critic_learning_rate: null
  env_kwargs: {}
  fast: true
  gamma: 0.99
  gradient_steps: 1
  learning_rate: 0.001
  learning_starts: 10000
  n_envs: 1
  n_timesteps: 50000
  noise:
    dt: 1.0
    increments: uniform
    initial_noise: null
    mean: 0.0
    sigma: 0.1
    theta: 1.0
    type: ornstein-uhlenbeck
  num_threads: 1
  optimize_memory_usage: false
  optimizer: adam
  policy: MlpPolicy
  policy_kwargs:
    final_layer_bound: 0.003
    init: paper
    layer_norm: none
    net_arch:
    - 400
    - 300
    optimizer_kwargs: null
  replay_buffer_kwargs:
    timeout_as_terminal: false
  tau: 0.005
  train_freq: 1
provenance:
  code_version: 6eb78ff
  command: python -m sb3_cheetah.train --algo ddpg --env HalfCheetah-v5 --entry HalfCheetah-v5-paper
    -f sweeps/runs/verdicts/best/best/seed_103/trial_3 --seed 103 --verbose 0 --eval-freq
    5000 --final-eval-episodes 10 -params num_threads:1
  cpu:
  - capability: AVX2
    family_model: 25/1
    model_name: AMD EPYC
  final_mean_return: 2500.9957606
  final_returns:
  - 2713.0
  - 2770.5
  - 3111.4
  - 621.5
  - 1350.6
  - 2974.4
  - 2690.5
  - 2944.2
  - 3000.3
  - 2833.5
  row: best
  seed: 103
  seeds_of_this_row:
    100: 2097.4435710999996
    101: 3561.0294598
    102: 3802.4480785
    103: 2500.9957606
    104: 713.356239
  setting: the paper's best configuration (HalfCheetah-v5-paper), the lower median
    of its 5 seeds
  study: sb3_cheetah-verdicts-best
  table: best
  trained_by_code_versions:
  - 6eb78ff
