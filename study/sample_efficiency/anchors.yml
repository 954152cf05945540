# Published HalfCheetah returns at small budgets, which docs/sample-efficiency.md places the round beside.
# return_50k/100k/300k: mean over seeds of the published per-seed results (final evaluation return at that step
# unless the protocol says otherwise); HalfCheetah-v4 unless env says. As given in the issue that asked for this
# work, to be checked against each source before the page quotes them (checked: false until then).
anchors:
  - {agent: "SimbaV2, update-to-data 8", seeds: 5, return_50k: 6622, return_100k: 7505, return_300k: 9286,
     adds: normalised residual networks, source: "SimbaV2 repository, results/", checked: false}
  - {agent: "BRO, update-to-data 10", seeds: 5, return_50k: 6504, return_100k: 8330, return_300k: 10391,
     adds: "wide regularised critic, resets", source: "SimbaV2 repository, results/", checked: false}
  - {agent: "REDQ, update-to-data 20", seeds: 10, return_50k: 6477, return_100k: 7823, return_300k: 9657,
     adds: "critic ensemble, min over a random subset", source: "SimbaV2 repository, results/", checked: false}
  - {agent: "DroQ, update-to-data 20", seeds: 10, return_50k: 6383, return_100k: 7744, return_300k: 9464,
     adds: dropout + LayerNorm critic, source: "SimbaV2 repository, results/", checked: false}
  - {agent: "CrossQ, update-to-data 1", seeds: 10, return_50k: 6345, sd_50k: 832, return_100k: 8112,
     return_300k: 10012, adds: "batch renormalisation in the critic, no target networks",
     source: "SimbaV2 repository, results/", checked: false}
  - {agent: MR.Q, seeds: 10, return_50k: 5422, return_100k: 7873, return_300k: 10835,
     adds: "model-based representation, TD3-style actor", source: "MR.Q repository, results/gym_results.txt",
     checked: false}
  - {agent: SAC, seeds: 10, return_50k: 4212, return_100k: 6156, return_300k: 8593, adds: "-",
     source: "SimbaV2 repository, results/", checked: false}
  - {agent: "Spinning Up DDPG", env: HalfCheetah-v3, seeds: 10, return_50k: 2300, return_100k: 4300,
     return_300k: 7800, adds: "-", source: "Spinning Up benchmark plot (read off it: approximate)", checked: false}
