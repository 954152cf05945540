"""The RL Zoo's own tools on this package's runs: ``--gym-packages sb3_cheetah.zoo``.

The zoo's scripts (``python -m rl_zoo3.enjoy``, ``rl_zoo3.record_video``, ...) import every module named by
``--gym-packages`` before they load a model; importing this one makes the zoo's ``ddpg`` load and run
:class:`~sb3_cheetah.algorithm.PaperDDPG` (with its fast update, should the script train on). Without it the zoo's
plain ``DDPG`` loads our zips too (they are in SB3's format). Nothing changes until it is imported, so other code
using the zoo keeps SB3's DDPG::

    python -m rl_zoo3.enjoy --algo ddpg --env HalfCheetah-v5 -f logs --no-render --gym-packages sb3_cheetah.zoo
"""

from __future__ import annotations

from rl_zoo3 import utils

from sb3_cheetah.algorithm import PaperDDPG

# The zoo's scripts look algorithms up in this one dict (``from rl_zoo3 import ALGOS`` is the same object).
utils.ALGOS["ddpg"] = PaperDDPG
