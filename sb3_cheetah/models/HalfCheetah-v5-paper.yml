config:
  batch_size: 32
  buffer_size: 10000
  critic_learning_rate: null
  env_kwargs: null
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
    net_arch:
    - 400
    - 300
    optimizer_kwargs: null
  replay_buffer_kwargs:
    timeout_as_terminal: false
  tau: 0.005
  train_freq: 1
provenance:
  command: 'python -m sb3_cheetah.train --algo ddpg --env HalfCheetah-v5
    --entry HalfCheetah-v5 -f sweeps/runs/ou/theta_1.0__sigma_0.1__50k/seed_1/trial_1
    --seed 1 --verbose 0 --eval-freq 5000 --final-eval-episodes 10 -params num_threads:1
    noise:{sigma: 0.1, theta: 1.0, type: ornstein-uhlenbeck}'
  final_mean_return: 3600.2960162000004
  final_returns:
  - 3407.52358
  - 3894.611946
  - 3877.140912
  - 3493.57803
  - 3574.197623
  - 3336.658638
  - 3749.227738
  - 3573.082216
  - 3541.457613
  - 3555.481866
  row: theta 1.0, sigma 0.1, 50k
  seed: 1
  seeds_of_this_row:
    0: 2426.8027875000002
    1: 3600.2960162000004
    2: 1756.1035820000002
    3: 2156.2301664
    4: 670.8014239000001
  setting: the paper's best configuration (--entry HalfCheetah-v5-paper)
  table: ou
