# The verdicts' sequential plan, committed before any of its runs (the rule: study/verdicts/README.md).
# Runs go into their own studies, sb3_cheetah-verdicts-<table> (docs/trials/), never mixed with the first sweep's.
round: verdicts
first_seed: 100      # seeds 100, 101, ... (the first block): never used by the study, the tunings (1000-1102) or the holdout rounds (2000-9009)
batch: 5             # seeds added to each row that is still in an undecided comparison, per look
cap: 20              # seeds a row at most: looks at 5, 10, 15 and 20 seeds (amendment 3: 40 for the claims it names)
alpha: 0.05          # each verdict type's false-positive rate over all four looks
looks: 4             # each look tests at alpha / looks = 0.0125 (Bonferroni over looks)
margin: 1000         # equivalence margin in return: one seed-to-seed sd of the best configuration
                     # (1,047 over the paper entry's 70 holdout seeds, docs/trials/holdout.jsonl), rounded down
one_sided_best_from: 2   # amendment 1 (README.md): from look 2 a best claim's equivalence is one-sided
# Amendment 2 (README.md): each CPU kind is a block with seeds of its own (first_seed above: the first kind's), a
# comparison's look k holds its first k complete chunks of `batch` seeds, each test is stratified by block. A kind
# gets its block here, committed, before its first run; its seeds: first seed .. first seed + cap - 1.
blocks:
  "AMD EPYC (family/model 25/1, AVX2)": 100
  "Intel(R) Xeon(R) Processor @ 2.60GHz (family/model 6/106, AVX512)": 200
  "AMD EPYC (family/model 26/2, AVX512)": 300
# Amendment 3 (README.md), committed before any run past 20 seeds a row: four later looks (25, 30, 35 and 40 seeds
# a row; a block's seeds: first seed .. first seed + 39), each test at each of them at `level`; only the claims
# named here get chunks past the first four looks (every claim is judged at each look its rows complete).
later:
  looks: 4
  level: 0.002       # alpha / 25: the simulated rate of each verdict type over all eight looks stays at most alpha
  claims:
    - "Batch 32 is best"
    - "Decaying the noise (adaptive) does not beat constant Gaussian noise"
    - "Adam beats RMSProp"
    - "A 10,000-transition buffer is best"
# The rows each claim compares (claims: hyperparams/experiments.yml), in the order the first batch runs them:
# the claims that few seeds can decide first. The best configuration runs once, in the best table.
rows:
  best: [best]
  optimizer: [SGD, RMSProp]
  gamma: ["0.3", "0.9"]
  rho: ["5e-4", "5e-2", "5e-1", "1"]
  gaussian: ["mu 0, sigma 0.05"]
  adaptive: ["0-0.2, d 50k, 50k"]
  total_steps: ["100000"]
  buffer_size: ["100", "1000", "5000", "8000", "20000", "50000"]
  batch_size: ["8", "16", "64", "128", "256"]
  random_steps: ["0", "10", "100", "500", "1000", "2000", "6000", "8000", "15000", "20000"]
