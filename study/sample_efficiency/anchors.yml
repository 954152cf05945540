# Published HalfCheetah-v4 returns at small budgets, which docs/sample-efficiency.md places the round beside.
# return_*: mean over seeds, sd_*: their standard deviation, of the evaluation return ("avg_return") at that step
# (the nearest logged step: 49,998 for a few) in the result files of the SimbaV2 repository
# (github.com/dojeon-ai/SimbaV2, commit 14fafb2, results/baseline/<file>.csv), recomputed from the per-seed rows.
anchors:
  - {agent: "SimbaV2, update-to-data 8", file: simbaV2_utd8, seeds: 5, adds: normalised residual networks,
     return_50k: 6622, sd_50k: 1211, return_100k: 7505, return_300k: 9286}
  - {agent: "BRO, update-to-data 10", file: bro_utd10, seeds: 5, adds: "wide regularised critic, resets",
     return_50k: 6504, sd_50k: 1287, return_100k: 8330, return_300k: 10391}
  - {agent: "REDQ, update-to-data 20", file: redq_utd20, seeds: 10, adds: "critic ensemble, min over a random subset",
     return_50k: 6477, sd_50k: 563, return_100k: 7823, return_300k: 9657}
  - {agent: "DroQ, update-to-data 20", file: droq_utd20, seeds: 10, adds: dropout + LayerNorm critic,
     return_50k: 6383, sd_50k: 841, return_100k: 7744, return_300k: 9464}
  - {agent: "CrossQ, update-to-data 1", file: crossq, seeds: 10,
     adds: "batch renormalisation in the critic, no target networks",
     return_50k: 6345, sd_50k: 832, return_100k: 8112, return_300k: 10012}
  - {agent: MR.Q, file: mrq, seeds: 10, adds: "model-based representation, TD3-style actor",
     return_50k: 5422, sd_50k: 884, return_100k: 7872, return_300k: 10835}
  - {agent: SAC, file: sac, seeds: 10, adds: "-", return_50k: 4212, sd_50k: 525, return_100k: 6156, return_300k: 8593}
# Not in those files, and read off a plot (approximate, no spread): OpenAI Spinning Up's DDPG on HalfCheetah-v3
# (spinningup.openai.com, "Benchmarks for Spinning Up Implementations"); not checked against raw results.
  - {agent: "Spinning Up DDPG (v3, read off its plot)", file: null, seeds: 10, adds: "-", return_50k: 2300,
     sd_50k: null, return_100k: 4300, return_300k: 7800}
