# The paper's experiments (section 6, Tables 1-8) as data, for `python -m sb3_cheetah.sweep`.
# Every row starts from `base` (an entry of hyperparams/ddpg.yml: the paper's best configuration) and changes
# only `params` (the same keys as ddpg.yml / -params). `paper` is the paper's single-run reward on
# HalfCheetah-v2; we run HalfCheetah-v5 (same observation, action, reward and episode length).
base: HalfCheetah-v5-paper

tables:
  # The paper's best configuration itself. Every table's row that is this setting (buffer 10,000, batch 32,
  # 50,000 steps, ...) shows these runs, made once with more seeds (`sweep --best-seeds`, 5 by default).
  best:
    title: "The paper's best configuration"
    rows:
      - {label: "best", params: {}, paper: 3873}

  buffer_size:
    title: "Table 1: replay buffer size"
    rows:
      - {label: "100", params: {buffer_size: 100}, paper: 341}
      - {label: "1000", params: {buffer_size: 1000}, paper: 653}
      - {label: "5000", params: {buffer_size: 5000}, paper: 1953}
      - {label: "8000", params: {buffer_size: 8000}, paper: 3063}
      - {label: "10000", params: {buffer_size: 10000}, paper: 3873}
      - {label: "20000", params: {buffer_size: 20000}, paper: 2419}
      - {label: "50000", params: {buffer_size: 50000}, paper: 919}

  batch_size:
    title: "Table 2: batch size"
    rows:
      - {label: "8", params: {batch_size: 8}, paper: -142}
      - {label: "16", params: {batch_size: 16}, paper: 2548}
      - {label: "32", params: {batch_size: 32}, paper: 3873}
      - {label: "64", params: {batch_size: 64}, paper: 569}
      - {label: "128", params: {batch_size: 128}, paper: -208}
      - {label: "256", params: {batch_size: 256}, paper: 970}

  total_steps:
    title: "Table 3: total steps"
    rows:
      - {label: "10000", params: {n_timesteps: 10000}, paper: -1.63}
      - {label: "20000", params: {n_timesteps: 20000}, paper: -368}
      - {label: "30000", params: {n_timesteps: 30000}, paper: 2760}
      - {label: "40000", params: {n_timesteps: 40000}, paper: 2767}
      - {label: "50000", params: {n_timesteps: 50000}, paper: 3873}
      - {label: "60000", params: {n_timesteps: 60000}, paper: 3845}
      - {label: "80000", params: {n_timesteps: 80000}, paper: 3866}
      - {label: "100000", params: {n_timesteps: 100000}, paper: 3892}
      - {label: "500000", params: {n_timesteps: 500000}, paper: 1256}

  random_steps:
    title: "Table 4: initial random steps"
    rows:
      - {label: "0", params: {learning_starts: 0}, paper: -687}
      - {label: "10", params: {learning_starts: 10}, paper: 1948}
      - {label: "100", params: {learning_starts: 100}, paper: 108}
      - {label: "500", params: {learning_starts: 500}, paper: 1557}
      - {label: "1000", params: {learning_starts: 1000}, paper: 3026}
      - {label: "2000", params: {learning_starts: 2000}, paper: 1458}
      - {label: "6000", params: {learning_starts: 6000}, paper: -106}
      - {label: "8000", params: {learning_starts: 8000}, paper: 3774}
      - {label: "10000", params: {learning_starts: 10000}, paper: 3873}
      - {label: "15000", params: {learning_starts: 15000}, paper: 2737}
      - {label: "20000", params: {learning_starts: 20000}, paper: 1623}

  gamma:
    title: "Section 6.4: discount factor"
    rows:
      - {label: "0.3", params: {gamma: 0.3}, paper: -85}
      - {label: "0.9", params: {gamma: 0.9}, paper: 1555}
      - {label: "0.99", params: {gamma: 0.99}, paper: 3873}

  rho:
    title: "Table 5: soft-update rate rho (our tau, eq. 11)"
    rows:
      - {label: "5e-4", params: {tau: 0.0005}, paper: 236}
      - {label: "5e-3", params: {tau: 0.005}, paper: 3873}
      - {label: "5e-2", params: {tau: 0.05}, paper: 2129}
      - {label: "5e-1", params: {tau: 0.5}, paper: -39}
      - {label: "1", params: {tau: 1.0}, paper: -600}

  optimizer:
    title: "Section 6.1: optimizer"
    rows:
      - {label: "SGD", params: {optimizer: sgd}, paper: -16}
      - {label: "RMSProp", params: {optimizer: rmsprop}, paper: 3263}
      - {label: "Adam", params: {optimizer: adam}, paper: 3873}

  gaussian:
    title: "Table 6: Gaussian noise"
    rows:
      - {label: "mu 0, sigma 1.0", params: {noise: {type: gaussian, mean: 0.0, sigma: 1.0}}, paper: -16}
      - {label: "mu 0, sigma 0.1", params: {noise: {type: gaussian, mean: 0.0, sigma: 0.1}}, paper: 2461}
      - {label: "mu 0, sigma 0.2", params: {noise: {type: gaussian, mean: 0.0, sigma: 0.2}}, paper: 370}
      - {label: "mu 0, sigma 0.4", params: {noise: {type: gaussian, mean: 0.0, sigma: 0.4}}, paper: 2527}
      - {label: "mu 0, sigma 0.05", params: {noise: {type: gaussian, mean: 0.0, sigma: 0.05}}, paper: 3398}
      - {label: "mu 0, sigma 0.01", params: {noise: {type: gaussian, mean: 0.0, sigma: 0.01}}, paper: -296}

  adaptive:
    title: "Table 7: adaptive Gaussian noise"
    rows:
      - {label: "1-5, d 100k, 50k", params: {noise: {type: adaptive-gaussian, sigma_min: 1.0, sigma_max: 5.0, decay_period: 100000}}, paper: -200}
      - {label: "0-0.4, d 50k, 50k", params: {noise: {type: adaptive-gaussian, sigma_min: 0.0, sigma_max: 0.4, decay_period: 50000}}, paper: 769}
      - {label: "0-1.0, d 50k, 50k", params: {noise: {type: adaptive-gaussian, sigma_min: 0.0, sigma_max: 1.0, decay_period: 50000}}, paper: 297}
      - {label: "0-0.2, d 50k, 50k", params: {noise: {type: adaptive-gaussian, sigma_min: 0.0, sigma_max: 0.2, decay_period: 50000}}, paper: 2885}
      - {label: "0-0.05, d 50k, 50k", params: {noise: {type: adaptive-gaussian, sigma_min: 0.0, sigma_max: 0.05, decay_period: 50000}}, paper: 2237}
      - {label: "0-0.1, d 50k, 50k", params: {noise: {type: adaptive-gaussian, sigma_min: 0.0, sigma_max: 0.1, decay_period: 50000}}, paper: 1325}
      - {label: "0.2-1, d 50k, 50k", params: {noise: {type: adaptive-gaussian, sigma_min: 0.2, sigma_max: 1.0, decay_period: 50000}}, paper: 772}
      - {label: "0.2-1, d 50k, 100k", params: {n_timesteps: 100000, noise: {type: adaptive-gaussian, sigma_min: 0.2, sigma_max: 1.0, decay_period: 50000}}, paper: 1776}
      - {label: "0-0.2, d 50k, 100k", params: {n_timesteps: 100000, noise: {type: adaptive-gaussian, sigma_min: 0.0, sigma_max: 0.2, decay_period: 50000}}, paper: 293}
      - {label: "0-0.6, d 100k, 50k", params: {noise: {type: adaptive-gaussian, sigma_min: 0.0, sigma_max: 0.6, decay_period: 100000}}, paper: 593}

  ou:
    title: "Table 8: Ornstein-Uhlenbeck noise (the paper's uniform increments, dt 1)"
    rows:
      - {label: "theta 1.0, sigma 0.1, 50k", params: {noise: {type: ornstein-uhlenbeck, theta: 1.0, sigma: 0.1, dt: 1.0, increments: uniform}}, paper: 3873}
      - {label: "theta 1.0, sigma 0.1, 100k", params: {n_timesteps: 100000, noise: {type: ornstein-uhlenbeck, theta: 1.0, sigma: 0.1, dt: 1.0, increments: uniform}}, paper: 3892}
      - {label: "theta 1.0, sigma 0.2, 50k", params: {noise: {type: ornstein-uhlenbeck, theta: 1.0, sigma: 0.2, dt: 1.0, increments: uniform}}, paper: 1877}
      - {label: "theta 1.0, sigma 0.3, 50k", params: {noise: {type: ornstein-uhlenbeck, theta: 1.0, sigma: 0.3, dt: 1.0, increments: uniform}}, paper: 2565}
      - {label: "theta 0.15, sigma 0.2, 50k", params: {noise: {type: ornstein-uhlenbeck, theta: 0.15, sigma: 0.2, dt: 1.0, increments: uniform}}, paper: -595}
      - {label: "theta 0.5, sigma 0.1, 50k", params: {noise: {type: ornstein-uhlenbeck, theta: 0.5, sigma: 0.1, dt: 1.0, increments: uniform}}, paper: 3448}
      - {label: "theta 0.5, sigma 0.1, 100k", params: {n_timesteps: 100000, noise: {type: ornstein-uhlenbeck, theta: 0.5, sigma: 0.1, dt: 1.0, increments: uniform}}, paper: 2145}
      - {label: "theta 0.7, sigma 0.1, 50k", params: {noise: {type: ornstein-uhlenbeck, theta: 0.7, sigma: 0.1, dt: 1.0, increments: uniform}}, paper: 2544}
      - {label: "theta 2.0, sigma 0.1, 50k", params: {noise: {type: ornstein-uhlenbeck, theta: 2.0, sigma: 0.1, dt: 1.0, increments: uniform}}, paper: -498}

  # Ours: beyond the paper.
  ou_increments:
    title: "Ours: OU increments (theta 1, sigma 0.1, dt 1), the paper's uniform vs textbook Gaussian"
    rows:
      - {label: "uniform (paper)", params: {noise: {type: ornstein-uhlenbeck, theta: 1.0, sigma: 0.1, dt: 1.0, increments: uniform}}, paper: 3873}
      - {label: "gaussian", params: {noise: {type: ornstein-uhlenbeck, theta: 1.0, sigma: 0.1, dt: 1.0, increments: gaussian}}}

  truncation:
    title: "Ours: the step-1000 time limit bootstrapped vs stored as terminal (the paper's code)"
    rows:
      - {label: "bootstrapped (ours)", params: {replay_buffer_kwargs: {timeout_as_terminal: false}}}
      - {label: "terminal (paper)", params: {replay_buffer_kwargs: {timeout_as_terminal: true}}, paper: 3873}

  update_path:
    title: "Ours: the fast update path vs SB3's own update (same algorithm, the fast path's learning check)"
    rows:
      - {label: "fast (default)", params: {fast: true}, paper: 3873}
      - {label: "stock SB3 update", params: {fast: false}}

# The paper's claims (its text), each checked against our runs by `python -m sb3_cheetah.report`: `best` (the row
# beats every other row of its table), `better` (the first row beats the second) or `not_better` (the first does
# not beat the second). Rows are [table, label]; the rows compared are the paper's own, fixed before any run.
claims:
  - claim: "A 10,000-transition buffer is best"
    evidence: "Table 1, 6.2: 3,873 at 10,000; 3,063 at 8,000, 2,419 at 20,000"
    best: [buffer_size, "10000"]
  - claim: "Batch 32 is best"
    evidence: "Table 2, 6.3: 3,873 at 32; 2,548 at 16, 569 at 64"
    best: [batch_size, "32"]
  - claim: "More than 50,000 steps does not help"
    evidence: "Table 3, 6.3: 3,892 at 100,000 vs 3,873 at 50,000; 1,256 at 500,000"
    not_better: [[total_steps, "100000"], [total_steps, "50000"]]
  - claim: "Initial random steps equal to the buffer size (10,000) are best"
    evidence: "Table 4, 6.3: 3,873 at 10,000; 3,774 at 8,000, 2,737 at 15,000"
    best: [random_steps, "10000"]
  - claim: "γ 0.99 is best"
    evidence: "6.4: 3,873 at 0.99, 1,555 at 0.9, -85 at 0.3"
    best: [gamma, "0.99"]
  - claim: "ρ (our τ) 5e-3 is best"
    evidence: "Table 5, 6.5: 3,873 at 5e-3; 2,129 at 5e-2, 236 at 5e-4"
    best: [rho, "5e-3"]
  - claim: "Adam beats RMSProp"
    evidence: "6.1: 3,873 vs 3,263"
    better: [[optimizer, Adam], [optimizer, RMSProp]]
  - claim: "Adam ≫ SGD"
    evidence: "6.1: 3,873 vs -16"
    better: [[optimizer, Adam], [optimizer, SGD]]
  - claim: "OU θ 1, σ 0.1 beats the best Gaussian noise"
    evidence: "6.6: 3,873 vs 3,398 (σ 0.05)"
    better: [[ou, "theta 1.0, sigma 0.1, 50k"], [gaussian, "mu 0, sigma 0.05"]]
  - claim: "OU θ 1, σ 0.1 beats the best adaptive Gaussian noise"
    evidence: "6.6: 3,873 vs 2,885 (0 to 0.2)"
    better: [[ou, "theta 1.0, sigma 0.1, 50k"], [adaptive, "0-0.2, d 50k, 50k"]]
  - claim: "Decaying the noise (adaptive) does not beat constant Gaussian noise"
    evidence: "6.6: best adaptive 2,885 vs best Gaussian 3,398"
    not_better: [[adaptive, "0-0.2, d 50k, 50k"], [gaussian, "mu 0, sigma 0.05"]]
