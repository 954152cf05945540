# The second pre-registered round (README.md beside this file, section 3). Its seeds, settings and rule are
# committed before its runs; the candidate is written here, and committed, before the round's first run.
seeds: [9100, 9101, 9102, 9103, 9104, 9105, 9106, 9107, 9108, 9109]
default: HalfCheetah-v5-layernorm   # HalfCheetah-v5 when the round ran (the same setting; README.md, section 7)
beside: []
# Chosen by section 3's steps 1-2, written and committed here before the round's first run: the highest mean over
# the eight tuning seeds 1100-1107 of the crossq search's four best trials on 1100-1102 (trials 3, 11, 12 and 17),
# the search's trial 12: 5,687 +- 1,124 (sd), worst 4,029, against trial 17's 5,176 (the record:
# docs/trials/sb3_cheetah-tune-crossq-confirm.jsonl; --best names it). Within the budget: each of its eight runs
# took at most 13.9 minutes beside another run; the round's alone run on its first seed is the measure.
candidate: HalfCheetah-v5-crossq-delay3
rule:  # the first round's (plan.yml)
  mean_at_least: 5500
  every_seed_at_least: 4000
  welch_two_sided_p_below: 0.05   # against the default on the same seeds, candidate mean higher
  minutes_alone_at_most: 15        # one run alone on the idle 2-core machine, /usr/bin/time
