"""Exploration noises of the paper (section 4): Ornstein-Uhlenbeck, Gaussian and adaptive Gaussian.

Each one is an SB3 :class:`~stable_baselines3.common.noise.ActionNoise`: it works alone and inside
:class:`~stable_baselines3.common.noise.VectorizedActionNoise`, pickles and deep-copies (the generator state
travels with it), and draws from its own seeded :class:`numpy.random.Generator` so runs repeat.
"""

from __future__ import annotations

from typing import Literal, get_args

import numpy as np
from stable_baselines3.common.noise import ActionNoise

Increments = Literal["gaussian", "uniform"]
INCREMENTS: tuple[str, ...] = get_args(Increments)  # the one list: the schema reads the Literal


def mean_and_sigma(
    mean: float | np.ndarray, sigma: float | np.ndarray, shape: tuple[int, ...] | None
) -> tuple[np.ndarray, np.ndarray, tuple[int, ...]]:
    """μ and σ (checked ≥ 0) as float arrays of ``shape``, by default the shape they broadcast to."""
    if np.any(np.asarray(sigma) < 0):
        raise ValueError(f"sigma={sigma}: must be >= 0")
    shape = shape or np.broadcast(np.asarray(mean), np.asarray(sigma)).shape
    mean_array, sigma_array = (np.broadcast_to(np.asarray(x, dtype=np.float64), shape).copy() for x in (mean, sigma))
    return mean_array, sigma_array, shape


class SeededNoise(ActionNoise):
    """Base class: a noise of ``shape`` with its own random generator.

    :param shape: shape of one draw (the action dimension)
    :param seed: seed of the generator; :meth:`seed` re-seeds it (the algorithm does so from its own seed)
    """

    def __init__(self, shape: tuple[int, ...], seed: int | None = None) -> None:
        super().__init__()
        self.shape = shape
        self._rng = np.random.default_rng(seed)

    def seed(self, seed: int | None) -> None:
        """Re-seed the generator (SB3's ``set_random_seed`` does not reach a noise's own generator)."""
        self._rng = np.random.default_rng(seed)

    @property
    def current_sigma(self) -> float:
        """Scale of the noise now, for logging (``noise/sigma``)."""
        raise NotImplementedError

    def fit_to(self, shape: tuple[int, ...]) -> None:
        """Take the action's ``shape`` when none was given (scalar μ and σ: one independent draw per dimension).

        :raises ValueError: when the noise has another shape than the action
        """
        if self.shape == shape:
            return
        if self.shape != ():
            raise ValueError(f"noise shape {self.shape} does not match the action space's shape {shape}")
        for name in ("mean", "sigma", "initial_noise", "noise_prev"):
            value = getattr(self, name, None)
            if isinstance(value, np.ndarray):
                setattr(self, name, np.broadcast_to(value, shape).copy())
        self.shape = shape


class OrnsteinUhlenbeckNoise(SeededNoise):
    r"""Discretised Ornstein-Uhlenbeck process, eq. (8): :math:`x \leftarrow x + \theta(\mu - x)dt + \sigma\Delta W`.

    ``increments="gaussian"`` gives the textbook process, :math:`\Delta W \sim N(0, dt)`: stationary mean
    :math:`\mu`, variance :math:`\sigma^2 dt / (1 - (1 - \theta dt)^2)` and lag-1 autocorrelation
    :math:`1 - \theta dt`. ``increments="uniform"`` is what the paper's code did (section 4.0.1):
    :math:`\Delta W \sim U[0, 1)`, which is not mean-zero. With the paper's best setting (θ = 1, dt = 1) the drift
    cancels the state, so each draw is i.i.d. uniform in :math:`[\mu, \mu + \sigma)`: the "correlated" noise is in
    fact uncorrelated and biased by +σ/2. Under Gaussian increments the same θ = 1, σ = 0.1, dt = 1 is i.i.d.
    N(μ, 0.01); SB3's own OU uses dt = 0.01, which with θ = 1 is strongly correlated (autocorrelation 0.99).

    :param mean: μ, scalar or one value per action dimension
    :param sigma: σ ≥ 0, scalar or one value per action dimension
    :param theta: θ ≥ 0, the rate of mean reversion
    :param dt: the time step (> 0)
    :param initial_noise: the state after :meth:`reset` (default: zeros, as in the paper)
    :param increments: ``"gaussian"`` or ``"uniform"``
    :param shape: shape of a draw, needed when ``mean`` and ``sigma`` are scalars
    :param seed: seed of the noise's own generator
    """

    def __init__(
        self,
        mean: float | np.ndarray = 0.0,
        sigma: float | np.ndarray = 0.1,
        theta: float = 1.0,
        dt: float = 1.0,
        initial_noise: float | np.ndarray | None = None,
        increments: Increments = "gaussian",
        shape: tuple[int, ...] | None = None,
        seed: int | None = None,
    ) -> None:
        if increments not in INCREMENTS:
            raise ValueError(f"increments={increments!r}: allowed values are {', '.join(INCREMENTS)}")
        if dt <= 0:
            raise ValueError(f"dt={dt}: must be > 0")
        if theta < 0:
            raise ValueError(f"theta={theta}: must be >= 0")
        mean_array, sigma_array, shape = mean_and_sigma(mean, sigma, shape)
        super().__init__(shape, seed)
        self.mean, self.sigma = mean_array, sigma_array
        self.theta = float(theta)
        self.dt = float(dt)
        self.increments: Increments = increments
        init = np.zeros(shape) if initial_noise is None else np.asarray(initial_noise, dtype=np.float64)
        self.initial_noise = np.broadcast_to(init, shape).copy()
        self.noise_prev = self.initial_noise.copy()

    def __call__(self) -> np.ndarray:
        if self.increments == "gaussian":
            dw = self._rng.normal(0.0, np.sqrt(self.dt), size=self.shape)
        else:
            dw = self._rng.random(size=self.shape)
        x = self.noise_prev + self.theta * (self.mean - self.noise_prev) * self.dt + self.sigma * dw
        self.noise_prev = x
        return x

    def reset(self) -> None:
        self.noise_prev = self.initial_noise.copy()

    @property
    def stationary_mean(self) -> np.ndarray:
        """Long-run mean of the process: μ, plus σ/(2θ·dt) under uniform increments (inf without mean reversion)."""
        if self.increments == "gaussian":
            return self.mean.copy()
        with np.errstate(divide="ignore"):
            return self.mean + self.sigma * 0.5 / (self.theta * self.dt)

    @property
    def current_sigma(self) -> float:
        return float(np.mean(self.sigma))

    def __repr__(self) -> str:
        return (
            f"OrnsteinUhlenbeckNoise(mu={self.mean}, sigma={self.sigma}, theta={self.theta}, dt={self.dt}, "
            f"increments={self.increments})"
        )


class GaussianNoise(SeededNoise):
    """Uncorrelated Gaussian noise N(μ, σ²) per action dimension (section 4.0.2).

    :param mean: μ, scalar or per dimension
    :param sigma: σ ≥ 0, scalar or per dimension
    :param shape: shape of a draw, needed when ``mean`` and ``sigma`` are scalars
    :param seed: seed of the noise's own generator

    Draws are independent of each other, so :meth:`reset` is :class:`ActionNoise`'s no-op.
    """

    def __init__(
        self,
        mean: float | np.ndarray = 0.0,
        sigma: float | np.ndarray = 0.1,
        shape: tuple[int, ...] | None = None,
        seed: int | None = None,
    ) -> None:
        mean_array, sigma_array, shape = mean_and_sigma(mean, sigma, shape)
        super().__init__(shape, seed)
        self.mean, self.sigma = mean_array, sigma_array

    def __call__(self) -> np.ndarray:
        return self._rng.normal(self.mean, self.sigma)

    @property
    def current_sigma(self) -> float:
        return float(np.mean(self.sigma))

    def __repr__(self) -> str:
        return f"GaussianNoise(mu={self.mean}, sigma={self.sigma})"


class AdaptiveGaussianNoise(SeededNoise):
    r"""Gaussian noise whose σ decays linearly, eq. (9): :math:`\sigma_t = \sigma_{max} - (\sigma_{max} - \sigma_{min})
    \min(1, t/d)`.

    ``t`` counts environment steps over the whole run, not per episode: :meth:`reset` (called at each episode end)
    leaves it alone. Standalone, each draw advances ``t`` by one; inside :class:`~sb3_cheetah.algorithm.PaperDDPG`
    the algorithm sets ``t`` to its ``num_timesteps`` before each draw, so σ is right with several envs and after
    ``save``/``load`` or a resume.

    :param sigma_max: σ at t = 0
    :param sigma_min: σ from t = d on (0 ≤ σ_min ≤ σ_max)
    :param decay_period: d > 0, in environment steps
    :param mean: μ of the noise
    :param shape: shape of a draw (default: μ's shape; ``PaperDDPG`` gives a scalar-μ noise the action's shape)
    :param seed: seed of the noise's own generator
    """

    def __init__(
        self,
        sigma_max: float = 0.2,
        sigma_min: float = 0.0,
        decay_period: int = 50_000,
        mean: float | np.ndarray = 0.0,
        shape: tuple[int, ...] | None = None,
        seed: int | None = None,
    ) -> None:
        if sigma_min < 0:
            raise ValueError(f"sigma_min={sigma_min}: must be >= 0")
        if sigma_min > sigma_max:
            raise ValueError(f"sigma_min={sigma_min} > sigma_max={sigma_max}: sigma_min must be <= sigma_max")
        if decay_period <= 0:
            raise ValueError(f"decay_period={decay_period}: must be > 0")
        shape = shape if shape is not None else np.shape(mean)
        super().__init__(shape, seed)
        self.sigma_max = float(sigma_max)
        self.sigma_min = float(sigma_min)
        self.decay_period = int(decay_period)
        self.mean = np.broadcast_to(np.asarray(mean, dtype=np.float64), shape).copy()
        self.t = 0

    def sigma_at(self, t: int) -> float:
        """σ after ``t`` environment steps, eq. (9)."""
        return self.sigma_max - (self.sigma_max - self.sigma_min) * min(1.0, t / self.decay_period)

    @property
    def current_sigma(self) -> float:
        return self.sigma_at(self.t)

    def __call__(self) -> np.ndarray:
        draw = self._rng.normal(self.mean, self.current_sigma, size=self.shape)
        self.t += 1
        return draw

    def __repr__(self) -> str:
        return (
            f"AdaptiveGaussianNoise(sigma_max={self.sigma_max}, sigma_min={self.sigma_min}, "
            f"decay_period={self.decay_period}, t={self.t})"
        )


NOISE_CLASSES: dict[str, type[SeededNoise]] = {
    "ornstein-uhlenbeck": OrnsteinUhlenbeckNoise,
    "gaussian": GaussianNoise,
    "adaptive-gaussian": AdaptiveGaussianNoise,
}
"""Registry from the ``type`` of a YAML ``noise`` mapping to its class."""
