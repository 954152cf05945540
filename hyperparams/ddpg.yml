# DDPG hyperparameters, zoo shape: one entry per env id (rl_zoo3's hyperparams/ddpg.yml layout).
# Read with yaml.safe_load and validated (sb3_cheetah/config.py); nothing here is evaluated as Python.
# Keys are PaperDDPG's keyword arguments (plus the zoo's n_timesteps, n_envs, env_kwargs, noise_type/noise_std);
# `noise.type` picks a noise class and its other keys are that class's keyword arguments. A key left out gets the
# constructor's default.
#
# The paper's best configuration (section 6, reward 3873 on HalfCheetah-v2). We run HalfCheetah-v5:
# same 17-D observation, 6-D action, reward (eq. 10) and 1000-step episodes; v2 needs mujoco-py.
paper: &paper
  n_timesteps: 50000
  policy: MlpPolicy
  learning_starts: 10000        # "initial random steps" = buffer size (Table 4)
  buffer_size: 10000            # Table 1
  replay_buffer_kwargs:
    timeout_as_terminal: false  # bootstrap through the step-1000 time limit; the paper's code treated it as terminal
  batch_size: 32                # Table 2
  gamma: 0.99                   # section 6.4
  tau: 0.005                    # the paper's rho of eq. (11), Table 5
  train_freq: 1                 # one gradient step per environment step
  gradient_steps: 1
  optimizer: adam               # section 6.1
  # The paper does not give learning rates: 1e-3 for both networks is SB3's DDPG default and the common choice for
  # 400-300 networks on MuJoCo (TD3 paper's DDPG baseline). The critic takes learning_rate unless
  # critic_learning_rate says otherwise.
  learning_rate: 1.0e-3
  noise:
    type: ornstein-uhlenbeck    # Table 8, theta 1.0, sigma 0.1
    theta: 1.0
    sigma: 0.1
    mean: 0.0
    # The paper's code: dt = 1 and Wiener increments drawn from U[0, 1) (section 4.0.1). With theta = 1 this
    # is i.i.d. noise in [0, 0.1): see docs/noise.md. Set increments: gaussian for the textbook process.
    dt: 1.0
    increments: uniform
  policy_kwargs:
    net_arch: [400, 300]        # the paper's figure 2 does not give sizes; 400-300 is DDPG's original choice
    init: paper                 # hidden layers U[-1/sqrt(fan_in), +], final layers U[-3e-3, 3e-3] (section 6.1)
    final_layer_bound: 3.0e-3

# The paper's best configuration, unchanged: the paper's tables use it (hyperparams/experiments.yml).
HalfCheetah-v5-paper: *paper
HalfCheetah-v4: *paper

# The earlier default (HalfCheetah-v5 until the sample-efficiency study's third round replaced it, below): search
# trial 47 (python -m sb3_cheetah.tune, tuning seeds 1000-1002), the setting of trial 45 with its critic's hidden
# layers layer-normalised (Linear -> LayerNorm -> ReLU). Trial 45 had replaced the earlier
# default (Gaussian 0.1, batch 64 x 2, lr 1e-3, tau 0.005: search trial 0) on the fresh seeds 4000-4009 (a higher
# mean with Welch's p < 0.05); trial 47 replaced trial 45 after it met both targets (mean >= 3,873, worst seed >=
# 2,500) on the fresh seeds 6000-6009 and 7000-7009, where trial 45 missed the worst-seed one, with a higher mean
# on both (docs/tuning.md). Versus the paper's entry: a buffer that keeps all 50,000 steps, 5,000 random steps,
# four gradient steps on batches of 32 per environment step, separate learning rates for actor and critic that
# fall linearly to 0 over the run, a slower target update (tau 0.0016), Gaussian noise whose sigma falls linearly
# from 0.052 to 0 instead of the paper's OU (i.i.d. U[0, 0.1), docs/noise.md), and the critic's layer norm.
HalfCheetah-v5-layernorm:
  n_timesteps: 50000
  policy: MlpPolicy
  learning_starts: 5000
  buffer_size: 50000
  replay_buffer_kwargs: {timeout_as_terminal: false}
  batch_size: 32
  gamma: 0.99
  tau: 0.0015596463611928116
  train_freq: 1
  gradient_steps: 4
  optimizer: adam
  learning_rate: lin_0.00015963785939882458
  critic_learning_rate: lin_0.002833790310523676
  noise: {type: adaptive-gaussian, sigma_max: 0.052461683612986525, sigma_min: 0.0, decay_period: 50000, mean: 0.0}
  policy_kwargs: {net_arch: [400, 300], init: paper, final_layer_bound: 3.0e-3, layer_norm: critic}

# DDPG with CrossQ's update (Bhatt et al. 2024): no target networks, the critic batch-renormalised (Q(s, a) and
# Q(s', mu(s')) from one pass, so both share its statistics), Adam's beta1 0.5, rates 1e-3 constant, two updates a
# step on batches of 128. The crossq search's trial 11 (python -m sb3_cheetah.tune --space crossq --study
# sb3_cheetah-tune-crossq --best --trial 11; tuning seeds 1100-1102), chosen by the rule of
# study/sample_efficiency/README.md before its round; the earlier default's buffer, random steps, gamma, init and
# noise. tau stays as that entry's: without target networks no soft update reads it.
HalfCheetah-v5-crossq: &crossq
  n_timesteps: 50000
  policy: MlpPolicy
  learning_starts: 5000
  buffer_size: 50000
  replay_buffer_kwargs: {timeout_as_terminal: false}
  batch_size: 128
  gamma: 0.99
  tau: 0.0015596463611928116
  train_freq: 1
  gradient_steps: 2
  optimizer: adam
  learning_rate: 0.001
  target_networks: false
  policy_delay: 1
  noise: {type: adaptive-gaussian, sigma_max: 0.052461683612986525, sigma_min: 0.0, decay_period: 50000, mean: 0.0}
  policy_kwargs:
    net_arch: {pi: [400, 300], qf: [400, 300]}
    init: paper
    final_layer_bound: 3.0e-3
    layer_norm: none
    batch_norm: true
    optimizer_kwargs: {betas: [0.5, 0.999]}

# DDPG with CrossQ's update and TD3's delayed policy updates: the critic batch-renormalised and no target networks
# as above, one update a step on batches of 256, the actor and its optimizer stepped on every third critic update
# (policy_delay). The crossq search's trial 12 (python -m sb3_cheetah.tune --space crossq --study
# sb3_cheetah-tune-crossq --best --trial 12), chosen before its round by section 3 of
# study/sample_efficiency/README.md: the highest mean over the eight tuning seeds 1100-1107 of the search's four
# best trials (docs/sample-efficiency.md). Its round: study/sample_efficiency/plan-2.yml.
HalfCheetah-v5-crossq-delay3:
  <<: *crossq
  batch_size: 256
  gradient_steps: 1
  policy_delay: 3

# The same with a wider critic (512-512) and the actor's pre-tanh penalty (PaperPolicy's pre_tanh_penalty, 1e-3,
# against an actor saturated at its bounds). The crossq search's trial 24 (python -m sb3_cheetah.tune --space crossq
# --study sb3_cheetah-tune-crossq --best --trial 24), chosen before its round by section 6 of
# study/sample_efficiency/README.md: the highest mean over the eight tuning seeds 1100-1107 of the search's ten best
# trials (docs/sample-efficiency.md). Its round: study/sample_efficiency/plan-3.yml, which met the rule that makes it
# the default (study/sample_efficiency/README.md, sections 2 and 7).
HalfCheetah-v5-crossq-delay3-wide: &default
  <<: *crossq
  batch_size: 256
  gradient_steps: 1
  policy_delay: 3
  policy_kwargs:
    net_arch: {pi: [400, 300], qf: [512, 512]}
    init: paper
    final_layer_bound: 3.0e-3
    layer_norm: none
    batch_norm: true
    pre_tanh_penalty: 1.0e-3
    optimizer_kwargs: {betas: [0.5, 0.999]}

# The default, what `python -m sb3_cheetah.train` runs: the setting above (docs/sample-efficiency.md; what to expect
# of it: its fourth round, study/sample_efficiency/plan-4.yml).
HalfCheetah-v5: *default

# The 1M-step setting (docs/scale.md): CleanRL's DDPG for MuJoCo (256-256 networks with PyTorch's default init,
# Adam 3e-4 for both networks, Gaussian noise 0.1, 25,000 random steps, a buffer that keeps every step), with the
# actor updated at every gradient step as in DDPG (CleanRL's script delays it by default: TD3's trick), on batches
# of 128 instead of CleanRL's 256: the update costs half as much, so a run takes about an hour on a 2-core CPU
# with another run beside it (docs/scale.md has the returns of both batch sizes, three seeds each).
HalfCheetah-v5-1M: &million
  n_timesteps: 1000000
  policy: MlpPolicy
  learning_starts: 25000
  buffer_size: 1000000
  replay_buffer_kwargs: {timeout_as_terminal: false}
  batch_size: 128
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  optimizer: adam
  learning_rate: 3.0e-4
  noise: {type: gaussian, sigma: 0.1, mean: 0.0}
  policy_kwargs: {net_arch: [256, 256], init: torch}

# CleanRL's own batch of 256 (its published 10,374 on HalfCheetah-v4), for comparison.
HalfCheetah-v5-1M-cleanrl:
  <<: *million
  batch_size: 256

# Our variant: the textbook OU process (Gaussian increments), everything else the paper's.
HalfCheetah-v5-gaussian-ou:
  <<: *paper
  noise: {type: ornstein-uhlenbeck, theta: 1.0, sigma: 0.1, mean: 0.0, dt: 1.0, increments: gaussian}

# rl_zoo3's DDPG defaults for MuJoCo (its hyperparams/ddpg.yml, HalfCheetah-v4 entry), for comparison.
HalfCheetah-v5-zoo: &zoo
  n_timesteps: 1000000
  policy: MlpPolicy
  learning_starts: 10000
  noise_type: normal
  noise_std: 0.1
  gradient_steps: 1
  train_freq: 1
  learning_rate: 1.0e-3
  batch_size: 256
  buffer_size: 1000000
  policy_kwargs:
    net_arch: [400, 300]
    init: torch                 # SB3's networks use PyTorch's default init

# Small classic-control entry for tests and quick checks.
Pendulum-v1:
  n_timesteps: 15000
  policy: MlpPolicy
  learning_starts: 1000
  buffer_size: 15000
  batch_size: 64
  gamma: 0.98
  noise: {type: gaussian, sigma: 0.1}
