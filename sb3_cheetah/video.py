"""Videos of a policy: off-screen rendering with a floor that lasts, files at the environment's frame rate, and
TensorBoard videos during training.

HalfCheetah's floor is a plane: MuJoCo collides with a plane as if it were infinite, and its ``size`` only sets how
far it is drawn (40 m in gymnasium's model, which a running cheetah passes in a few hundred steps). The rendering
environment loads a copy of gymnasium's model whose floor is drawn 2 km wide (:func:`render_kwargs`); the physics
is the same, which ``tests/test_video.py`` checks by equal returns.
"""

from __future__ import annotations

import hashlib
import os
import re
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from tensorboard.compat.proto.summary_pb2 import Summary

from sb3_cheetah.callbacks import tensorboard_writer
from sb3_cheetah.files import atomic_save

FLOOR_SIZE = "2000 2000 40"
TEXREPEAT = "3000 3000"  # gymnasium's 60 over 40 m, times 50
FRAME_SIZE: dict[str, Any] = {"width": 320, "height": 240}


# What each MuJoCo off-screen backend loads, and the Debian package that ships it.
GL_NEEDS: dict[str, list[tuple[str, str]]] = {
    "egl": [("libEGL.so.1", "libegl1"), ("libEGL_mesa.so.0", "libegl-mesa0"), ("dri/swrast_dri.so", "libgl1-mesa-dri")],
    "osmesa": [("libOSMesa.so.*", "libosmesa6")],
}


def library_dirs() -> list[Path]:
    """Where the dynamic loader looks for system libraries (LD_LIBRARY_PATH first)."""
    extra = [Path(p) for p in os.environ.get("LD_LIBRARY_PATH", "").split(":") if p]
    machine = os.uname().machine
    return [
        *extra,
        *(Path(p) for p in (f"/usr/lib/{machine}-linux-gnu", f"/lib/{machine}-linux-gnu", "/usr/lib64", "/usr/lib")),
    ]


def missing_gl_packages(backend: str, dirs: list[Path] | None = None) -> list[str]:
    """The Debian packages whose libraries an off-screen ``backend`` (``egl``, ``osmesa``) needs and cannot find.

    Mesa's EGL also needs a DRI driver: ``swrast_dri.so`` or, in newer Mesa, ``libgallium-*.so``.
    """
    dirs = library_dirs() if dirs is None else dirs
    # Mesa looks for its DRI drivers in LIBGL_DRIVERS_PATH when that is set, else in <libdir>/dri.
    drivers = [Path(p) for p in os.environ.get("LIBGL_DRIVERS_PATH", "").split(":") if p] or [d / "dri" for d in dirs]
    missing = []
    for pattern, package in GL_NEEDS.get(backend, []):
        if pattern.startswith("dri/"):
            found = any(list(d.glob(pattern[4:])) for d in drivers) or any(list(d.glob("libgallium*.so")) for d in dirs)
        else:
            found = any(list(d.glob(pattern)) for d in dirs)
        if not found:
            missing.append(package)
    return missing


def wide_floor_model() -> Path:
    """A copy of gymnasium's ``half_cheetah.xml`` with the floor drawn ``FLOOR_SIZE`` wide (written once)."""
    import gymnasium
    import mujoco

    source = Path(gymnasium.__file__).parent / "envs" / "mujoco" / "assets" / "half_cheetah.xml"
    text = source.read_text()
    wide = re.sub(r'(name="floor"[^>]*size=")[^"]*(")', rf"\g<1>{FLOOR_SIZE}\g<2>", text)
    # The checker texture repeats per floor: scale its repeat with the floor so its squares keep their size.
    wide = re.sub(r'(name="MatPlane"[^>]*texrepeat=")[^"]*(")', rf"\g<1>{TEXREPEAT}\g<2>", wide)
    # MuJoCo sizes the camera's near and far planes by the model's extent, which a 2 km floor would make 2 km
    # (clipping everything nearer than ~20 m): keep the original model's extent and centre.
    stat = mujoco.MjModel.from_xml_path(str(source)).stat
    centre = " ".join(f"{x:.6g}" for x in stat.center)
    wide = re.sub(
        r"(<mujoco[^>]*>)", rf'\g<1>\n  <statistic extent="{stat.extent:.6g}" center="{centre}"/>', wide, count=1
    )
    digest = hashlib.sha1(wide.encode()).hexdigest()[:12]
    target = Path(tempfile.gettempdir()) / f"sb3_cheetah-half_cheetah-{digest}.xml"
    if not target.is_file():
        tmp = target.with_name(f".{target.name}.{os.getpid()}")
        tmp.write_text(wide)
        os.replace(tmp, target)
    return target


def render_kwargs(env_id: str, camera: str | None = "track") -> dict[str, Any]:
    """Environment keywords for rendering ``env_id``: the tracking camera and, for HalfCheetah-v5, the wide floor."""
    import gymnasium as gym

    spec = gym.spec(env_id)
    kwargs: dict[str, Any] = {}
    if "mujoco" in str(spec.entry_point) and camera:
        kwargs["camera_name"] = camera
    if "half_cheetah_v5" in str(spec.entry_point):
        kwargs["xml_file"] = str(wide_floor_model())
    return kwargs


def frame_rate(env: Any) -> int:
    """The environment's own frame rate (``render_fps``: 20 for HalfCheetah, one frame per step)."""
    return int(env.metadata.get("render_fps") or 30)


def write_video(frames: list[np.ndarray], path: Path, fps: int) -> int:
    """Write ``frames`` as an mp4 or GIF at ``fps`` (atomically); the number of frames written.

    A GIF keeps every second frame at half the rate (it plays at the same speed, half the size).
    """
    import imageio.v2 as imageio  # type: ignore[import-untyped,unused-ignore]

    kept = frames[::2] if path.suffix == ".gif" else frames

    def save(tmp: Path) -> None:
        if path.suffix == ".gif":
            imageio.mimsave(tmp, list(kept), duration=2000 / fps, loop=0)  # type: ignore[arg-type]
            return
        with imageio.get_writer(tmp, fps=fps, codec="libx264", quality=7, macro_block_size=16) as writer:
            for frame in kept:
                writer.append_data(frame)  # type: ignore[attr-defined]

    atomic_save(save, path)
    return len(kept)


def gif_summary(tag: str, frames: list[np.ndarray], fps: int) -> Summary:
    """A TensorBoard image summary holding the episode as an animated GIF (what ``SummaryWriter.add_video``
    writes, and TensorBoard shows in its Images tab): every second frame at half the rate, so it plays in real time.

    Encoded here with imageio: torch's ``add_video`` needs moviepy < 2, whose GIF writer under current imageio
    stores 0 ms frame delays.
    """
    import imageio.v3 as iio

    gif = iio.imwrite("<bytes>", np.stack(frames[::2]), extension=".gif", duration=2000 / fps, loop=0)
    height, width = frames[0].shape[:2]
    image = Summary.Image(height=height, width=width, colorspace=3, encoded_image_string=gif)
    return Summary(value=[Summary.Value(tag=tag, image=image)])


def record_episode(model: Any, env: Any, seed: int, max_steps: int) -> tuple[list[np.ndarray], float]:
    """One deterministic episode (at most ``max_steps`` steps) of ``model`` in ``env``: its frames and return."""
    obs, _ = env.reset(seed=seed)
    frames, total = [env.render()], 0.0
    for _ in range(max_steps):
        action, _ = model.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, _ = env.step(action)
        total += float(reward)
        frames.append(env.render())
        if terminated or truncated:
            break
    return frames, total


class VideoCallback(BaseCallback):
    """Every ``video_freq`` steps, one deterministic episode of the current policy as a TensorBoard video
    (``video/episode`` in the Images tab, with ``video/episode_return``) and an mp4 in ``folder``.

    The episode runs in an environment of its own (created on first use, rendering off-screen), so the training
    environment, its random state and the training numbers are untouched.

    :param video_freq: steps between videos (in callback calls, one per vectorised step)
    :param env_id: the environment to render
    :param folder: where the mp4 files go (``videos/step_<N>.mp4`` in the run folder)
    :param length: at most this many steps per video
    :param seed: seed of the rendering environment's resets
    """

    def __init__(self, video_freq: int, env_id: str, folder: str | Path, length: int = 1000, seed: int = 0) -> None:
        super().__init__()
        self.video_freq, self.env_id, self.folder = video_freq, env_id, Path(folder)
        self.length, self.seed = length, seed
        self.env: Any = None
        self.written: list[Path] = []

    def _on_step(self) -> bool:
        if self.n_calls % self.video_freq == 0:
            self.record()
        return True

    def record(self) -> Path:
        import gymnasium as gym

        if self.env is None:
            self.env = gym.make(self.env_id, render_mode="rgb_array", **FRAME_SIZE, **render_kwargs(self.env_id))
        frames, episode_return = record_episode(self.model, self.env, self.seed, self.length)
        fps = frame_rate(self.env)
        writer = tensorboard_writer(self)
        if writer is not None:
            writer._get_file_writer().add_summary(gif_summary("video/episode", frames, fps), self.num_timesteps)
            writer.add_scalar("video/episode_return", episode_return, self.num_timesteps)
        self.folder.mkdir(parents=True, exist_ok=True)
        path = self.folder / f"step_{self.num_timesteps}.mp4"
        write_video(frames, path, fps)
        self.written.append(path)
        return path

    def _on_training_end(self) -> None:
        if self.env is not None:
            self.env.close()
            self.env = None
