# The pre-registered round of the sample-efficient setting (README.md beside this file). Committed before its runs.
seeds: [9000, 9001, 9002, 9003, 9004, 9005, 9006, 9007, 9008, 9009]
default: HalfCheetah-v5-layernorm   # HalfCheetah-v5 when the round ran (the same setting; README.md, section 7)
beside: [HalfCheetah-v5-paper]   # also run on the round's seeds and shown beside (not part of the rule)
# The setting chosen on the tuning seeds, written and committed here before the round's first run: the crossq
# search's trial 11 (two updates a step on batches of 128), the highest mean of both searches' trials finished on
# the three seeds, next to trial 3 (CrossQ's numbers), and within the budget alone (docs/sample-efficiency.md has
# both tables).
candidate: HalfCheetah-v5-crossq
# How (README.md): of both searches' trials finished on the three tuning seeds, the highest mean final return whose
# run takes at most 15 minutes alone on the idle machine (a run on a tuning seed, /usr/bin/time).
rule:
  mean_at_least: 5500
  every_seed_at_least: 4000
  welch_two_sided_p_below: 0.05   # against the default on the same seeds, candidate mean higher
  minutes_alone_at_most: 15        # one run alone on the idle 2-core machine, /usr/bin/time
# The stretch (not part of the rule): the candidate trained for 300,000 steps on three of the round's seeds, against
# a mean of 10,000 (CrossQ 10,012, BRO 10,391 at that step; anchors.yml).
longer: {n_timesteps: 300000, seeds: [9000, 9001, 9002], mean_at_least: 10000}
