# The fourth round (README.md beside this file, section 7): what to expect of the new default. Its seeds and
# settings are committed before its runs. It decides nothing: the third round (plan-3.yml) met its rule and so
# decided that its candidate becomes the default, which makes that round's mean for it flatter it; this round's
# is the estimate the README quotes, whatever it shows.
seeds: [9300, 9301, 9302, 9303, 9304, 9305, 9306, 9307, 9308, 9309]
# the new default: the third round's candidate, the crossq search's trial 24 (HalfCheetah-v5 after the promotion)
candidate: HalfCheetah-v5-crossq-delay3-wide
# the earlier default beside it on the same seeds (HalfCheetah-v5 until the promotion, which renames it)
default: HalfCheetah-v5-layernorm
beside: []
rule: null  # decides nothing
