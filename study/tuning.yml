# The search that chose the tuned default (HalfCheetah-v5-layernorm, the default entry until the sample-efficiency
# study replaced it) and the settings this study names (docs/tuning.md).
# The search: python -m sb3_cheetah.tune --study sb3_cheetah-tune-3 --enqueue study/tuning.yml --workers 2
#   -params num_threads:1. Three tuning seeds a trial (1000-1002). The two searches before it (two seeds a trial;
#   their database was lost before trials were recorded in docs/trials, docs/tuning-earlier.md) are present only
#   through their best settings, enqueued first.
study: sb3_cheetah-tune-3

# Settings of this search's trials, by trial number, in the search space of sb3_cheetah.tune.
trials:
  # The earlier default entry (the second search's trial 8), enqueued first.
  0: &trial0
    update: 64x2
    noise: gaussian
    noise_scale: 0.1
    buffer_size: 50000
    learning_starts: 5000
    actor_lr: 0.001
    critic_lr: 0.001
    lr_schedule: constant
    tau: 0.005
    gamma: 0.99
    net_arch: 400-300
    init: paper
    layer_norm: none
  # TPE's sample that beat trial 0 on the fresh seeds 4000-4009 and was the default until trial 47.
  45: &trial45
    update: 32x4
    noise: adaptive-gaussian
    noise_scale: 0.052461683612986525
    buffer_size: 50000
    learning_starts: 5000
    actor_lr: 0.00015963785939882458
    critic_lr: 0.002833790310523676
    lr_schedule: linear
    tau: 0.0015596463611928116
    gamma: 0.99
    net_arch: 400-300
    init: paper
    layer_norm: none
  # The default entry: trial 45 with its critic's hidden layers layer-normalised (the seeds trial 45 loses, it
  # loses by collapsing late or never leaving a poor start: what normalised critic features are known to prevent
  # at several updates per step), enqueued as a candidate while trial 45 was the default.
  47: &trial47
    <<: *trial45
    layer_norm: critic

# Enqueued once each, in this order, before TPE's own samples.
enqueue:
  - *trial0
  # The second search's best on its tuning seeds after its holdout runs (its trial 20, rates and τ rounded).
  - <<: *trial0
    noise: adaptive-gaussian
    noise_scale: 0.06
    actor_lr: 0.00035
    critic_lr: 0.002
    lr_schedule: linear
    tau: 0.0028
  - {<<: *trial0, update: 32x2}  # the second search's runner-up (its trial 12)
  - {<<: *trial0, noise_scale: 0.05}  # Table 6's best noise: Gaussian σ 0.05
  # Table 7's best schedule, σ from 0.2 to 0 over the run: every seed above 3,700 at 100,000 steps.
  - {<<: *trial0, noise: adaptive-gaussian, noise_scale: 0.2}
  - *trial47

# The settings the default entry had before the present one, oldest first.
earlier_defaults: [*trial0, *trial45]
