"""sb3_cheetah: the DDPG HalfCheetah study as a Stable-Baselines3 / RL Zoo extension."""

from sb3_cheetah import mujoco_log
from sb3_cheetah.algorithm import PaperDDPG
from sb3_cheetah.buffers import FIFOReplayBuffer
from sb3_cheetah.noise import AdaptiveGaussianNoise, GaussianNoise, OrnsteinUhlenbeckNoise
from sb3_cheetah.policies import PaperPolicy

__all__ = [
    "AdaptiveGaussianNoise",
    "FIFOReplayBuffer",
    "GaussianNoise",
    "OrnsteinUhlenbeckNoise",
    "PaperDDPG",
    "PaperPolicy",
]
__version__ = "0.1.0"

mujoco_log.install()  # MuJoCo's warnings through Python's: no MUJOCO_LOG.TXT, gymnasium's deprecation kept quiet
