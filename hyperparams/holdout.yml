# Final returns of the documented holdout seeds (python -m sb3_cheetah.holdout report)
HalfCheetah-v5:
  commit: cd29dc7
  n_timesteps: 50000
  returns: [4522.7, 3622.6, 3570.7, 1396.9, 3605.8, 2493.1, 2630.1, 2875.7, 3790.9,
    4643.5]
  seeds: [2000, 2001, 2002, 2003, 2004, 2005, 2006, 2007, 2008, 2009]
HalfCheetah-v5-paper:
  commit: cd29dc7
  n_timesteps: 50000
  returns: [1901.2, 3035.4, 2614.2, 2828.2, 935.0, 1487.9, 1121.9, 2819.4, 564.1,
    2230.6]
  seeds: [2000, 2001, 2002, 2003, 2004, 2005, 2006, 2007, 2008, 2009]
