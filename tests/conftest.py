"""Shared fixtures: real environments, CPU only."""

from __future__ import annotations

import warnings

import gymnasium as gym
import pytest


@pytest.fixture
def cheetah() -> gym.Env:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = gym.make("HalfCheetah-v5")
    yield env
    env.close()
