# The second pre-registered round (README.md beside this file, section 3). Its seeds, settings and rule are
# committed before its runs; the candidate is written here, and committed, before the round's first run.
seeds: [9100, 9101, 9102, 9103, 9104, 9105, 9106, 9107, 9108, 9109]
default: HalfCheetah-v5
beside: []
# Chosen by section 3's steps 1-2: the highest mean over eight tuning seeds (1100-1107) of the crossq search's four
# best trials on 1100-1102, within 15 minutes alone. Not chosen yet.
candidate: null
rule:  # the first round's (plan.yml)
  mean_at_least: 5500
  every_seed_at_least: 4000
  welch_two_sided_p_below: 0.05   # against the default on the same seeds, candidate mean higher
  minutes_alone_at_most: 15        # one run alone on the idle 2-core machine, /usr/bin/time
