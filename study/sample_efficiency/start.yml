# The ablation on the tuning seeds (README.md beside this file): the search's first trials, enqueued in this order
# (python -m sb3_cheetah.tune --space sample-efficient --enqueue study/sample_efficiency/start.yml ...).
# Each point is a trial's parameters in the sample-efficient space of sb3_cheetah.tune.
enqueue:
  # 0: the default entry then (HalfCheetah-v5, since named HalfCheetah-v5-layernorm) itself
  - &default
    update: 32x4
    actor_lr: 0.00015963785939882458
    critic_lr: 0.002833790310523676
    beta1: 0.9
    critic: 400-300
    tau: 0.0015596463611928116
    n_steps: 1
    reset_interval: 0
    noise_scale: 0.052461683612986525
    layer_norm: critic
  - {<<: *default, n_steps: 3}                      # 1: n-step targets alone
  - &twice {<<: *default, update: 32x8}            # 2: twice the updates alone
  - {<<: *twice, n_steps: 3}                        # 3: both
  # 4-7 add one option each to twice the updates (written before their runs, after 1's: 3-step targets alone lost
  # 1,200 of the default's return on the tuning seeds, so they no longer build on them)
  - {<<: *twice, reset_interval: 25000}             # 4: and one reset, at 25,000 steps
  - {<<: *twice, critic: 512-512}                   # 5: and a wider critic
  - {<<: *twice, beta1: 0.5}                        # 6: and Adam's β1 0.5
  - {<<: *twice, layer_norm: both}                  # 7: and the actor layer-normalised too
