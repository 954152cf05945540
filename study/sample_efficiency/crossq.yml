# CrossQ's update for DDPG on the tuning seeds (README.md beside this file): the crossq search's first trials,
# enqueued in this order (python -m sb3_cheetah.tune --space crossq --enqueue study/sample_efficiency/crossq.yml ...).
# Each point is a trial's parameters in the crossq space of sb3_cheetah.tune. Written before any of their runs.
enqueue:
  # 0: CrossQ's own numbers (rates 1e-3, constant; Adam's β1 0.5; batch 256, one update a step) on this package's
  #    networks (400-300) with the default's noise
  - &crossq
    update: 256x1
    actor_lr: 0.001
    critic_lr: 0.001
    lr_schedule: constant
    beta1: 0.5
    critic: 400-300
    noise_scale: 0.052461683612986525
    policy_delay: 1
  # Amended after point 0's first two runs, before any run of the others: CrossQ's wide critic (1,024 a layer,
  # first point 1) left out, as its update costs about six times point 0's (8x the critic's multiply-adds) and so
  # could not fit the 15-minute budget; the remaining points in the order of what they cost.
  - {<<: *crossq, lr_schedule: linear}  # 1: the rates decayed linearly to 0, as the default's
  - {<<: *crossq, update: 128x2}        # 2: two updates a step on half the batch (the same samples a step)
  # Added after point 0's runs, before any run of it: TD3's delayed policy updates (the actor and its loss's pass
  # on every third update only), as CrossQ's own update has them; about a quarter less update time.
  - {<<: *crossq, policy_delay: 3}      # 3: CrossQ's policy delay
  # Added when point 1 lost tuning seed 1101 (its actor saturated before the first evaluation: -596 throughout),
  # before any run of it: the default's own rates (a slow actor, a fast critic), decayed linearly as there.
  - {<<: *crossq, lr_schedule: linear, actor_lr: 0.00015963785939882458, critic_lr: 0.002833790310523676}  # 4
  # Two updates of the whole batch a step (first point 3) left out before its runs: about twice point 0's update
  # time, beyond the 15-minute budget, as the wide critic.
  # Added while the round of plan.yml ran, before any run of them: the actor's pre-tanh penalty (PaperPolicy's
  # pre_tanh_penalty, SAC's first version's 1e-3), against the saturated actor that lost tuning seed 1101 to
  # points 1 and 4 (-596 and 1,717: every action at its bound, tanh passing the actor no gradient). The last
  # session's closing note named it as the remedy to try should a saturation remain; it was not tried before the
  # round because no constant-rate point had saturated. (The round's first seed saturated too, seen before these
  # lines were written: the penalty was designed from the tuning seeds, and any round of it has seeds of its own.)
  - {<<: *crossq, update: 128x2, pre_tanh_penalty: 0.001}  # 5: the round's candidate (point 2) with the penalty
  - {<<: *crossq, lr_schedule: linear, actor_lr: 0.00015963785939882458, critic_lr: 0.002833790310523676, pre_tanh_penalty: 0.001}  # 6: point 4 with it
  # Added after the second round (plan-2.yml), before any run of them (README.md beside this file, section 4). Both
  # come from the tuning seeds' record alone: the round's seeds choose nothing. The pre-tanh penalty against the
  # saturated actor that lost tuning seeds 1101 (point 1), 1104 (point 2's confirm) and 1105 (point 0's confirm),
  # none of the penalty's eight tuning seeds under point 6; on point 3 (the confirm's best, trial 12), which never
  # had the penalty. Then the same with its rates decayed linearly to 0, against its evaluations' late drop on
  # tuning seed 1102 (5,600 at 45,000 steps, 4,148 at 50,000).
  - {<<: *crossq, policy_delay: 3, pre_tanh_penalty: 0.001}  # 7: point 3 with the penalty
  - {<<: *crossq, policy_delay: 3, pre_tanh_penalty: 0.001, lr_schedule: linear}  # 8: point 7, rates decayed
  # Added while points 7-8's confirm ran, before any run of them (README.md beside this file, section 5): the actor's
  # Polyak average acts (PaperDDPG's actor_average, τ̄), against the swings of the periodic evaluations on tuning
  # seeds without target networks (trial 12 on 1105: 3,596, 1,811, 2,889 at 30,000-40,000 steps; trial 17 on 1106:
  # 3,475, 311, 5,123). τ̄ 0.005 is DDPG's own τ (about 200 actor updates, 600 steps at policy delay 3); 0.002 a
  # longer average (1,500 steps), which lags the learning actor more.
  - {<<: *crossq, policy_delay: 3, pre_tanh_penalty: 0.001, actor_average: 0.005}  # 9: point 7, its average acting
  - {<<: *crossq, policy_delay: 3, pre_tanh_penalty: 0.001, actor_average: 0.002}  # 10: the same, a longer average
  # Added after section 5's confirm, before any run of them (README.md beside this file, section 6): CrossQ's wide
  # critic (2,048 units in its paper) at the width this space allows within the time budget, 512-512 (about twice
  # the 400-300 critic's multiply-adds), on point 7 (no seed of its eight lost to a saturated actor) and on point 3
  # (trial 12, the highest mean over eight tuning seeds).
  - {<<: *crossq, policy_delay: 3, pre_tanh_penalty: 0.001, critic: 512-512}  # 11: point 7, the critic 512-512
  - {<<: *crossq, policy_delay: 3, critic: 512-512}  # 12: point 3, the critic 512-512
