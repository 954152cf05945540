# Published 1M-step DDPG on HalfCheetah, which docs/scale.md places its runs beside (python -m study.scale report).
# protocol: how each measured its number, for the figure's legend (our curves are deterministic evaluations).
references:
  - who: CleanRL `ddpg_continuous_action.py`
    return: 10374
    measured_on: HalfCheetah-v4, 3 seeds (± 157), actor updated every 2nd step
    protocol: training episodes with noise, v4
  - who: OpenAI Spinning Up DDPG (PyTorch)
    return: 10000
    measured_on: HalfCheetah-v3, 10 seeds, 400-300 networks; about 10,000 read off its benchmark plot, which runs 3M steps
    protocol: read off a plot, v3
  - who: TD3 paper, re-tuned DDPG ("our DDPG")
    return: 8577
    measured_on: HalfCheetah-v1, 10 seeds, max over evaluations
    protocol: max over evaluations, v1
  - who: TD3 paper, DDPG with the original hyperparameters
    return: 3306
    measured_on: HalfCheetah-v1, 10 seeds
    protocol: max over evaluations, v1
