"""Models in SB3's format: stock ``stable_baselines3.DDPG.load`` reads what ``PaperDDPG`` saves, and back."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch as th
import yaml
from stable_baselines3 import DDPG

from sb3_cheetah import config as cfg
from sb3_cheetah.algorithm import PaperDDPG
from sb3_cheetah.fast import layout

MODELS = Path(__file__).resolve().parents[1] / "sb3_cheetah" / "models"


def trained(tmp_path: Path, **kwargs) -> PaperDDPG:
    model = PaperDDPG(env="Pendulum-v1", learning_starts=100, seed=3, device="cpu", **kwargs)
    model.learn(300)
    return model


def observations(n: int = 20) -> np.ndarray:
    return np.random.default_rng(0).uniform(-1, 1, (n, 3)).astype(np.float32)


def same_actions(a: DDPG, b: DDPG, obs: np.ndarray) -> None:
    """The same deterministic actions, to float32 rounding: the fast path stores each weight transposed (one flat
    tensor), so a matrix product may take another kernel than on stock SB3's contiguous weight and sum in another
    order: a few float32 epsilons of each pre-activation's magnitude (tens, after 1M steps of training)."""
    np.testing.assert_allclose(a.predict(obs, deterministic=True)[0], b.predict(obs, deterministic=True)[0], atol=1e-4)


def optimizer_tensors(optimizer: th.optim.Optimizer) -> list[th.Tensor]:
    return [v for s in optimizer.state.values() for v in s.values() if isinstance(v, th.Tensor)]


@pytest.mark.parametrize("layer_norm", ["none", "both"])
def test_stock_sb3_loads_a_saved_model_and_acts_the_same(tmp_path: Path, layer_norm: str) -> None:
    model = trained(tmp_path, policy_kwargs={"layer_norm": layer_norm})
    model.save(tmp_path / "m.zip")
    stock = DDPG.load(tmp_path / "m.zip", device="cpu")
    ours = PaperDDPG.load(tmp_path / "m.zip", device="cpu")
    obs = observations()
    assert np.array_equal(ours.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])
    same_actions(stock, ours, obs)
    # Stock SB3's optimizers, one entry per parameter, hold the moments of the fast path's flat ones.
    for name in ("actor", "critic"):
        flat_state = getattr(model, name).optimizer.state_dict()["state"][0]
        stock_optimizer = getattr(stock, name).optimizer
        params = list(getattr(stock, name).parameters())
        assert len(stock_optimizer.state) == len(params) > 1
        for key in ("exp_avg", "exp_avg_sq"):
            per_param = [stock_optimizer.state[p][key] for p in params]
            assert [t.shape for t in per_param] == [p.shape for p in params]
            # A weight's moments are stored transposed in the flat layout.
            assert th.equal(th.cat([t.t().reshape(-1) if t.dim() == 2 else t for t in per_param]), flat_state[key])


def test_save_then_load_keeps_the_flat_optimizer_state_to_the_bit(tmp_path: Path) -> None:
    model = trained(tmp_path)
    model.save(tmp_path / "m.zip")
    loaded = PaperDDPG.load(tmp_path / "m.zip", device="cpu")
    for name in ("actor", "critic"):
        a, b = getattr(model, name).optimizer, getattr(loaded, name).optimizer
        assert len(b.param_groups[0]["params"]) == 1  # the flat layout again
        assert all(th.equal(x, y) for x, y in zip(optimizer_tensors(a), optimizer_tensors(b), strict=True))
        assert len(optimizer_tensors(a)) == 3  # step, exp_avg, exp_avg_sq


def test_a_stock_sb3_model_loads_into_the_flat_layout(tmp_path: Path) -> None:
    stock = DDPG("MlpPolicy", "Pendulum-v1", learning_starts=100, seed=1, device="cpu")
    stock.learn(200)
    stock.save(tmp_path / "s.zip")
    ours = PaperDDPG.load(tmp_path / "s.zip", device="cpu")
    assert ours._fast_update is not None
    flat_state = ours.critic.optimizer.state_dict()["state"][0]
    params = list(stock.critic.parameters())
    moments = [stock.critic.optimizer.state[p]["exp_avg"] for p in params]
    assert th.equal(flat_state["exp_avg"], th.cat([m.t().reshape(-1) if m.dim() == 2 else m for m in moments]))
    obs = observations()
    same_actions(stock, ours, obs)


def test_a_zip_in_the_earlier_flat_format_still_loads(tmp_path: Path) -> None:
    model = trained(tmp_path)
    model.save(tmp_path / "m.zip")
    # Rewrite the two optimizer entries in the flat layout that earlier versions saved.
    with zipfile.ZipFile(tmp_path / "m.zip") as src, zipfile.ZipFile(tmp_path / "old.zip", "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename in ("actor.optimizer.pth", "critic.optimizer.pth"):
                optimizer = getattr(model, item.filename.split(".")[0]).optimizer
                with dst.open(item.filename, "w") as f:
                    th.save(optimizer.state_dict(), f)
                continue
            dst.writestr(item, data)
    old = th.load(zipfile.Path(tmp_path / "old.zip", "actor.optimizer.pth").open("rb"), weights_only=False)
    assert old["param_groups"][0]["params"] == [0]
    loaded = PaperDDPG.load(tmp_path / "old.zip", device="cpu")
    for a, b in zip(optimizer_tensors(model.actor.optimizer), optimizer_tensors(loaded.actor.optimizer), strict=True):
        assert th.equal(a, b)


def test_a_state_for_another_network_is_one_line() -> None:
    params = [th.nn.Parameter(th.zeros(3, 2)), th.nn.Parameter(th.zeros(3))]
    wrong = {"state": {}, "param_groups": [{"lr": 1e-3, "params": [0, 1, 2]}]}
    with pytest.raises(ValueError, match="3 parameters in 1 groups: this network has 2"):
        layout.flat(wrong, params)


@pytest.mark.parametrize("name", sorted(p.stem for p in MODELS.glob("*.zip")))
def test_stock_sb3_replays_the_shipped_models(name: str) -> None:
    stock = DDPG.load(MODELS / f"{name}.zip", device="cpu")
    ours = PaperDDPG.load(MODELS / f"{name}.zip", device="cpu")
    obs = np.random.default_rng(0).normal(size=(20, 17)).astype(np.float32)
    same_actions(stock, ours, obs)


@pytest.mark.parametrize("name", sorted(p.stem for p in MODELS.glob("*.zip")))
def test_each_shipped_model_was_trained_with_its_entrys_setting(name: str) -> None:
    """A model's name is the ``ddpg.yml`` entry ``enjoy --entry`` plays it for: its provenance's setting is that
    entry's (a renamed or promoted entry takes its model with it)."""
    trained_with = yaml.safe_load((MODELS / f"{name}.yml").read_text())["config"]
    assert cfg.setting_key(cfg.canonical(trained_with)) == cfg.setting_key(cfg.entry_setting(name))


def test_saved_optimizer_state_shares_no_memory_with_the_live_one(tmp_path: Path) -> None:
    """``get_parameters`` hands out copies: another model that loads them (in memory) and trains on does not move
    this one's Adam moments (a (1, n) weight's transposed slice is contiguous as it is, so it needs an explicit
    copy)."""
    model = trained(tmp_path)
    before = [t.clone() for t in optimizer_tensors(model.critic.optimizer)]
    for state in model.get_parameters()["critic.optimizer"]["state"].values():
        for value in state.values():
            if isinstance(value, th.Tensor):
                value.add_(1.0)
    assert all(th.equal(a, b) for a, b in zip(before, optimizer_tensors(model.critic.optimizer), strict=True))
