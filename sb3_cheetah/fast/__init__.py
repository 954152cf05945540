"""The fast DDPG update: SB3's algorithm with less overhead per step, in plain parts.

Same maths as ``TD3.train`` with DDPG's settings (one critic, no target smoothing, policy delay 1):

* critic: minimise (Q(s, a) − (r + γ (1 − d) Q'(s', μ'(s'))))², eq. (4);
* actor: maximise Q(s, μ(s)), eq. (5);
* targets: x' ← τ x + (1 − τ) x', eq. (11).

The parts, one job each (``tests/test_fast.py`` checks an update against SB3's from the same weights and batch):

* :mod:`~sb3_cheetah.fast.update`: the step itself, on the policy's networks, with γ and τ given per step;
* :mod:`~sb3_cheetah.fast.native`: the same step as one C++ call (the same ops, the same floats), compiled on
  first use, where it applies;
* :mod:`~sb3_cheetah.fast.mlp`: forward and backward of the ReLU MLPs written out (``addmm``, ``relu_``,
  ``mm(out=...)`` into the flat gradient; LayerNorm through the kernels autograd calls): no autograd graph, and
  the actor's loss does not compute gradients for the critic's weights that would be thrown away;
* :mod:`~sb3_cheetah.fast.flat`: every network's parameters and gradients in one flat tensor, so an optimizer
  step is one (fused, for Adam) call on one tensor and the Polyak update one ``lerp_``;
* :mod:`~sb3_cheetah.fast.sampler`: minibatches drawn with ``torch.randint`` from zero-copy views of the buffer;
* :mod:`~sb3_cheetah.fast.actor`: action selection on the actor's weights in numpy (through torch for a
  layer-normalised actor);
* :mod:`~sb3_cheetah.fast.denormals`: denormal floats flushed to zero in every thread;
* :mod:`~sb3_cheetah.private` (beside this package): the private APIs used, with their fallbacks.
"""

from sb3_cheetah.fast.actor import Actor
from sb3_cheetah.fast.denormals import flush_denormals
from sb3_cheetah.fast.sampler import Batch, BufferSampler
from sb3_cheetah.fast.update import FastUpdate, supports

__all__ = ["Actor", "Batch", "BufferSampler", "FastUpdate", "flush_denormals", "supports"]
