"""The 1M-step tool on a tiny budget: runs, the report's numbers read back from the runs, and the shipped model."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from sb3_cheetah import config as cfg
from sb3_cheetah import shipping
from sb3_cheetah.algorithm import PaperDDPG
from study import scale

TINY = ["n_timesteps:1500", "learning_starts:1000", "buffer_size:2000", "num_threads:1"]


@pytest.mark.slow
def test_run_report_and_ship(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "sweeps"
    argv = ["run", "--seeds", "3", "--out", str(out), "--save-freq", "500", "--eval-freq", "500", "-params", *TINY]
    assert scale.main(argv) == 0
    run = scale.run_folder(out, 3)
    assert run is not None and sorted(p.name for p in run.glob("rl_model_*_steps.zip"))  # checkpoints were taken
    assert scale.main(argv) == 0  # a finished seed is kept, not trained again
    assert len(list(run.glob("DDPG_*"))) == 1
    docs, models = tmp_path / "docs", tmp_path / "models"
    final = json.loads((run / "final_eval.json").read_text())["mean_return"]

    # The tiny run is not the entry's setting: named by what differs, not judged as the entry, not shipped as it.
    assert scale.main(["report", "--out", str(out), "--docs", str(docs)]) == 0
    text = (docs / "scale.md").read_text()
    assert "### `HalfCheetah-v5-1M` with buffer_size 2,000, learning_starts 1,000, n_timesteps 1,500" in text
    assert f"| 3 | {final:,.0f} |" in text and "`HalfCheetah-v5-1M`: No run has finished yet." in text
    with pytest.raises(SystemExit) as exit_:
        scale.main(["report", "--out", str(out), "--docs", str(tmp_path / "other"), "--ship", "--models", str(models)])
    assert exit_.value.code == 2 and not (tmp_path / "other").exists() and not models.exists()  # nothing written

    # An entry that is the tiny setting: its run is judged against the goals and ships.
    entry = {**cfg.load_file(cfg.DEFAULT_FILE)[scale.ENTRY], "n_timesteps": 1500, "learning_starts": 1000}
    (tmp_path / "ddpg.yml").write_text(yaml.safe_dump({scale.ENTRY: {**entry, "buffer_size": 2000}}))
    monkeypatch.setattr(cfg, "DEFAULT_FILE", tmp_path / "ddpg.yml")
    assert scale.main(["report", "--out", str(out), "--docs", str(docs), "--ship", "--models", str(models)]) == 0
    text = (docs / "scale.md").read_text()
    assert "### `HalfCheetah-v5-1M`\n" in text and "CleanRL" in text and "10,374" in text
    assert f"Mean final return {final:,.0f} ≥ 10,500: not met (one run: not compared with CleanRL's 10,374)" in text
    assert "1 of the 3 seeds have finished." in text
    assert (docs / "scale" / "curves.png").stat().st_size > 1000
    (stored,) = [json.loads(line) for line in (docs / "scale" / "runs.jsonl").read_text().splitlines()]
    assert [p[0] for p in stored["curve"]] == [500, 1000, 1500] and stored["sessions"] == 1
    assert 0 < stored["seconds"] < 600 and stored["steps_per_s"] > 0 and stored["final"] == final
    assert stored["setting"]["buffer_size"] == 2000 and "--seed 3" in stored["command"]
    assert stored["code_versions"] == [shipping.code_version()]
    shipped = PaperDDPG.load(models / "HalfCheetah-v5-1M.zip", device="cpu")
    trained = PaperDDPG.load(run / "HalfCheetah-v5.zip", device="cpu")
    obs = np.zeros((1, 17), dtype=np.float32)
    np.testing.assert_array_equal(
        shipped.predict(obs, deterministic=True)[0], trained.predict(obs, deterministic=True)[0]
    )
    provenance = yaml.safe_load((models / "HalfCheetah-v5-1M.yml").read_text())["provenance"]
    assert provenance["seed"] == 3 and provenance["final_mean_return"] == final
    assert provenance["trained_by_code_versions"] == [shipping.code_version()]


def test_session_time_excludes_the_time_between_sessions(tmp_path: Path) -> None:
    # A resumed run appends a second event file to DDPG_1: two sessions, 10 s and 20 s of training, 1,000 s apart.
    from torch.utils.tensorboard import SummaryWriter

    folder = tmp_path / "DDPG_1"
    for suffix, times, steps in ((".a", (0.0, 10.0), (0, 100)), (".b", (1010.0, 1030.0), (100, 300))):
        writer = SummaryWriter(str(folder), filename_suffix=suffix)
        for t, step in zip(times, steps, strict=True):
            writer.add_scalar("rollout/ep_rew_mean", 1.0, step, walltime=t)
        writer.close()
    assert len(scale.session_files(tmp_path)) == 2
    seconds, steps = scale.sessions_time(tmp_path)
    assert seconds == pytest.approx(30.0) and steps == 300
