"""Noises against their theory: stationary moments, autocorrelation, decay endpoints, seeding."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest
from stable_baselines3.common.noise import VectorizedActionNoise

from sb3_cheetah.noise import AdaptiveGaussianNoise, GaussianNoise, OrnsteinUhlenbeckNoise

N = 200_000


def draws(noise, n: int = N) -> np.ndarray:
    return np.array([noise() for _ in range(n)])


@pytest.mark.parametrize(
    ("theta", "dt", "sigma", "mu"), [(0.15, 0.1, 0.2, 0.0), (1.0, 0.5, 0.3, 0.5), (0.5, 1.0, 0.1, -0.2)]
)
def test_ou_gaussian_stationary_moments(theta: float, dt: float, sigma: float, mu: float) -> None:
    rho = 1.0 - theta * dt
    var = sigma**2 * dt / (1.0 - rho**2)
    noise = OrnsteinUhlenbeckNoise(mean=mu, sigma=sigma, theta=theta, dt=dt, initial_noise=mu, shape=(2,), seed=3)
    x = draws(noise)[1000:]  # past the (already stationary-started) transient
    n_eff = len(x) * (1 - rho) / (1 + rho)  # effective sample size of an AR(1) series
    # 5-sigma bounds: sd of the mean = sqrt(var / n_eff); sd of a variance estimate ≈ var * sqrt(2 / n_eff).
    assert np.all(np.abs(x.mean(0) - mu) < 5 * np.sqrt(var / n_eff))
    assert np.all(np.abs(x.var(0) - var) < 5 * var * np.sqrt(2 / n_eff))
    xc = x - x.mean(0)
    lag1 = (xc[1:] * xc[:-1]).mean(0) / xc.var(0)
    assert np.all(np.abs(lag1 - rho) < 5 * np.sqrt((1 - rho**2) / len(x)) + 1e-3)


def test_ou_uniform_paper_setting_is_iid_uniform() -> None:
    mu, sigma = 0.2, 0.1
    noise = OrnsteinUhlenbeckNoise(mean=mu, sigma=sigma, theta=1.0, dt=1.0, increments="uniform", shape=(6,), seed=0)
    x = draws(noise, 50_000)
    assert x.min() >= mu and x.max() < mu + sigma
    # mean of U[mu, mu+sigma) is mu + sigma/2, sd of one draw sigma/sqrt(12)
    assert np.all(np.abs(x.mean(0) - (mu + sigma / 2)) < 5 * sigma / np.sqrt(12 * len(x)))
    xc = x - x.mean(0)
    lag1 = (xc[1:] * xc[:-1]).mean(0) / xc.var(0)
    assert np.all(np.abs(lag1) < 5 / np.sqrt(len(x)))


def test_ou_reset_returns_initial_state() -> None:
    init = np.array([0.3, -0.1])
    noise = OrnsteinUhlenbeckNoise(sigma=0.5, theta=0.15, dt=0.01, initial_noise=init, shape=(2,), seed=1)
    for _ in range(100):
        noise()
    assert not np.allclose(noise.noise_prev, init)
    noise.reset()
    np.testing.assert_array_equal(noise.noise_prev, init)


def test_ou_rejects_bad_parameters() -> None:
    with pytest.raises(ValueError, match="increments"):
        OrnsteinUhlenbeckNoise(increments="laplace", shape=(1,))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="sigma"):
        OrnsteinUhlenbeckNoise(sigma=-0.1, shape=(1,))


def test_gaussian_moments() -> None:
    noise = GaussianNoise(mean=np.array([0.0, 1.0]), sigma=np.array([0.05, 0.4]), seed=2)
    x = draws(noise, 100_000)
    np.testing.assert_allclose(x.mean(0), [0.0, 1.0], atol=5 * 0.4 / np.sqrt(len(x)))
    np.testing.assert_allclose(x.std(0), [0.05, 0.4], rtol=5 * np.sqrt(1 / (2 * len(x))))


def test_adaptive_sigma_schedule() -> None:
    noise = AdaptiveGaussianNoise(sigma_max=0.4, sigma_min=0.1, decay_period=1000, shape=(3,))
    assert noise.sigma_at(0) == pytest.approx(0.4)
    assert noise.sigma_at(500) == pytest.approx(0.25)
    assert noise.sigma_at(1000) == pytest.approx(0.1)
    assert noise.sigma_at(2000) == pytest.approx(0.1)
    noise.t = 500
    assert noise.current_sigma == pytest.approx(0.25)


@pytest.mark.parametrize("t", [0, 250, 1000])
def test_adaptive_empirical_std_matches_sigma_t(t: int) -> None:
    noise = AdaptiveGaussianNoise(sigma_max=0.4, sigma_min=0.1, decay_period=1000, shape=(50_000,), seed=5)
    noise.t = t
    x = noise()
    expected = noise.sigma_at(t)
    assert abs(x.std() - expected) < 5 * expected / np.sqrt(2 * x.size)
    assert noise.t == t + 1  # standalone, each draw is one step


def test_adaptive_reset_keeps_t() -> None:
    noise = AdaptiveGaussianNoise(decay_period=10, shape=(1,))
    for _ in range(7):
        noise()
    noise.reset()
    assert noise.t == 7


def test_adaptive_rejects_bad_parameters() -> None:
    with pytest.raises(ValueError, match="sigma_min"):
        AdaptiveGaussianNoise(sigma_max=0.1, sigma_min=0.2)
    with pytest.raises(ValueError, match="decay_period"):
        AdaptiveGaussianNoise(decay_period=0)


@pytest.mark.parametrize(
    "make",
    [
        lambda: OrnsteinUhlenbeckNoise(sigma=0.1, shape=(6,), seed=7),
        lambda: GaussianNoise(sigma=0.1, shape=(6,), seed=7),
        lambda: AdaptiveGaussianNoise(shape=(6,), seed=7),
    ],
)
def test_seeded_copyable_and_vectorizable(make) -> None:
    a, b = make(), make()
    np.testing.assert_array_equal(draws(a, 10), draws(b, 10))
    clone, restored = copy.deepcopy(a), pickle.loads(pickle.dumps(a))
    np.testing.assert_array_equal(clone(), restored())
    vec = VectorizedActionNoise(make(), n_envs=3)
    out = vec()
    assert out.shape == (3, 6)
    # SB3 deep-copies one noise per env: the copies draw the same numbers (PaperDDPG reseeds them, see below)
    np.testing.assert_array_equal(out[0], out[1])


def test_two_envs_get_two_different_noise_streams() -> None:
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_cheetah import PaperDDPG

    model = PaperDDPG(
        "MlpPolicy",
        make_vec_env("Pendulum-v1", n_envs=2, seed=0),
        learning_starts=10,
        action_noise=OrnsteinUhlenbeckNoise(sigma=0.1, increments="gaussian"),
        seed=3,
    )
    model.learn(20)
    noise = model.action_noise
    assert isinstance(noise, VectorizedActionNoise)
    draws = np.array([noise() for _ in range(50)])  # (50, 2 envs, 1)
    assert not np.allclose(draws[:, 0], draws[:, 1])
    before = noise.noises[0].noise_prev.copy()
    noise.reset([1])  # an episode end in env 1 resets env 1's process only
    np.testing.assert_array_equal(noise.noises[1].noise_prev, np.zeros(1))
    np.testing.assert_array_equal(noise.noises[0].noise_prev, before)


@pytest.mark.parametrize(
    ("words", "python"),
    [
        ({"type": "ornstein-uhlenbeck"}, lambda: OrnsteinUhlenbeckNoise(shape=(6,))),
        ({"type": "gaussian"}, lambda: GaussianNoise(shape=(6,))),
        ({"type": "adaptive-gaussian"}, lambda: AdaptiveGaussianNoise(shape=(6,))),
    ],
    ids=["ou", "gaussian", "adaptive"],
)
def test_yaml_and_python_get_the_same_noise_from_the_same_words(words: dict, python) -> None:
    from sb3_cheetah import config as cfg

    entry = cfg.select_entry(cfg.load_file(cfg.DEFAULT_FILE), "HalfCheetah-v5-paper", cfg.DEFAULT_FILE)
    from_yaml, from_python = cfg.make_noise(cfg.resolve(entry, {"noise": words})["noise"], 6), python()
    assert type(from_yaml) is type(from_python)
    assert repr(from_yaml) == repr(from_python)
    for name in ("mean", "sigma", "theta", "dt", "increments", "initial_noise", "sigma_max", "sigma_min"):
        np.testing.assert_array_equal(getattr(from_yaml, name, None), getattr(from_python, name, None), name)
