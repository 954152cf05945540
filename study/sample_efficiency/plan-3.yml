# The third pre-registered round (README.md beside this file, sections 4 and 6). Its seeds, settings and rule are
# committed before its runs; the candidate is written here, and committed, before the round's first run.
seeds: [9200, 9201, 9202, 9203, 9204, 9205, 9206, 9207, 9208, 9209]
default: HalfCheetah-v5-layernorm   # HalfCheetah-v5 when the round ran (the same setting; README.md, section 7)
beside: []
# Chosen by section 6's steps 2-3, written and committed here before the round's first run: the highest mean over
# the eight tuning seeds 1100-1107 of the crossq search's ten best trials on 1100-1102, the search's trial 24 (point
# 11: trial 12's update with the pre-tanh penalty and the critic 512-512): 6,142 +- 1,046 (sd), worst 4,848, against
# trial 12's 5,687 and trial 25's 5,702 (the record: docs/trials/sb3_cheetah-tune-crossq-confirm.jsonl; --best
# names it). Within the budget: 8.1 minutes alone on its first tuning seed, 1100
# (docs/trials/sample-efficiency-alone.jsonl).
candidate: HalfCheetah-v5-crossq-delay3-wide
rule:  # the first round's (plan.yml)
  mean_at_least: 5500
  every_seed_at_least: 4000
  welch_two_sided_p_below: 0.05   # against the default on the same seeds, candidate mean higher
  minutes_alone_at_most: 15        # one run alone on the idle 2-core machine, /usr/bin/time
