"""Videos: the wide render-only floor keeps the physics, and training writes TensorBoard videos and mp4 files."""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import imageio.v3 as iio
import numpy as np
import pytest
from PIL import Image, ImageSequence
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from sb3_cheetah.algorithm import PaperDDPG
from sb3_cheetah.shipping import MODELS_DIR
from sb3_cheetah.video import missing_gl_packages, render_kwargs


def test_wide_floor_is_drawn_wide_and_changes_no_return() -> None:
    model = PaperDDPG.load(MODELS_DIR / "HalfCheetah-v5-paper.zip", device="cpu")
    returns = []
    for kwargs in ({}, {"xml_file": render_kwargs("HalfCheetah-v5")["xml_file"]}):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            env = gym.make("HalfCheetah-v5", **kwargs)
        obs, _ = env.reset(seed=4)
        total = 0.0
        for _ in range(1000):
            obs, reward, *_ = env.step(model.predict(obs, deterministic=True)[0])
            total += float(reward)
        floor = env.unwrapped.model.geom("floor").size.tolist()
        assert env.unwrapped.model.stat.extent == 8.0  # the camera's clip planes are sized by it: kept
        returns.append((total, floor))
        env.close()
    (plain, plain_floor), (wide, wide_floor) = returns
    assert plain == wide  # a plane collides as if infinite: its size only sets how far it is drawn
    assert plain_floor == [40.0, 40.0, 40.0] and wide_floor == [2000.0, 2000.0, 40.0]
    assert plain > 1000  # the cheetah ran far enough to leave gymnasium's 40 m floor


@pytest.mark.slow
def test_training_videos_in_tensorboard_and_mp4_change_no_number(tmp_path: Path) -> None:
    base = [
        sys.executable,
        "-m",
        "sb3_cheetah.train",
        "--entry",
        "HalfCheetah-v5-paper",  # one update a step: the property does not depend on the setting
        "-n",
        "2000",
        "-params",
        "learning_starts:500",
        "num_threads:1",
        "--eval-freq",
        "1000",
        "--eval-episodes",
        "1",
        "--final-eval-episodes",
        "1",
        "--seed",
        "1",
        "--verbose",
        "0",
    ]
    env = {**os.environ, "MUJOCO_GL": "egl"}
    finals = []
    for name, extra in (("plain", []), ("video", ["--video-freq", "1000", "--video-length", "60"])):
        cmd = [*base, "-f", str(tmp_path / name), *extra]
        result = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env)
        assert result.returncode == 0, result.stderr[-2000:]
        run = tmp_path / name / "ddpg" / "HalfCheetah-v5_1"
        finals.append(
            (
                json.loads((run / "final_eval.json").read_text())["returns"],
                np.load(run / "evaluations.npz")["results"].tolist(),
            )
        )
    assert finals[0] == finals[1]  # the rendering env is separate: training numbers are the same

    run = tmp_path / "video" / "ddpg" / "HalfCheetah-v5_1"
    (folder,) = run.glob("DDPG_*")
    acc = EventAccumulator(str(folder), size_guidance={"images": 0})
    acc.Reload()
    videos = acc.Images("video/episode")
    assert [v.step for v in videos] == [1000, 2000]
    for video in videos:
        assert video.encoded_image_string[:4] == b"GIF8"  # TensorBoard's animated image
        gif = Image.open(io.BytesIO(video.encoded_image_string))
        durations = [frame.info["duration"] for frame in ImageSequence.Iterator(gif)]
        # 61 frames, every second one at 10 fps: 3.1 s in real time (the encoder merges identical neighbours,
        # adding their durations, so the total is what is exact)
        assert sum(durations) == pytest.approx(3_100, abs=50) and gif.size == (320, 240)
    for step in (1000, 2000):
        mp4 = run / "videos" / f"step_{step}.mp4"
        assert iio.immeta(mp4, plugin="FFMPEG")["fps"] == 20
        assert sum(1 for _ in iio.imiter(mp4)) == 61  # the first observation and 60 steps


def test_gl_probe_names_the_missing_package(tmp_path: Path) -> None:
    """Where no library is found (an empty library path), the probe names each backend's Debian packages; on this
    machine it names at most those (OSMesa is optional: the README's EGL packages suffice)."""
    assert set(missing_gl_packages("egl")) <= {"libegl1", "libegl-mesa0", "libgl1-mesa-dri"}
    assert set(missing_gl_packages("osmesa")) <= {"libosmesa6"}
    assert missing_gl_packages("egl", [tmp_path]) == ["libegl1", "libegl-mesa0", "libgl1-mesa-dri"]
    assert missing_gl_packages("osmesa", [tmp_path]) == ["libosmesa6"]


def test_record_without_a_dri_driver_is_one_line_naming_it(tmp_path: Path) -> None:
    # Mesa's EGL finds no software driver in an empty LIBGL_DRIVERS_PATH: as if libgl1-mesa-dri were missing.
    (tmp_path / "dri").mkdir()
    cmd = [
        sys.executable,
        "-m",
        "sb3_cheetah.enjoy",
        "--entry",
        "HalfCheetah-v5-paper",
        "-f",
        str(tmp_path / "none"),
        "-n",
        "10",
        "--record",
        str(tmp_path / "x.mp4"),
    ]
    env = {**os.environ, "MUJOCO_GL": "egl", "LIBGL_DRIVERS_PATH": str(tmp_path / "dri")}
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        "error: MUJOCO_GL='egl': off-screen rendering needs libgl1-mesa-dri (Debian: apt-get install libgl1-mesa-dri)"
    ]
    assert not (tmp_path / "x.mp4").exists()
