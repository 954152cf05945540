"""``python -m sb3_cheetah.enjoy``: replay a trained agent, print its returns, optionally record a video.

The zoo's flags: ``--algo ddpg --env HalfCheetah-v5 -f logs --exp-id N`` (0: the latest run), ``--load-best``,
``--load-checkpoint STEPS``, ``-n`` steps, ``--seed``, ``--no-render``; actions are deterministic (DDPG's
policy is; exploration noise is for training only). ``--record out.mp4`` (or ``.gif``) renders
off-screen (``MUJOCO_GL=egl`` by default, or ``osmesa``) and draws each episode's return on the frames. With no
run in the log folder it plays the model shipped in the package, when there is one.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from sb3_cheetah.config import ConfigError
from sb3_cheetah.errors import fail
from sb3_cheetah.shipping import MODELS_DIR
from sb3_cheetah.video import frame_rate, missing_gl_packages, render_kwargs, write_video

GL_HELP = (
    "install Debian's libegl1, libegl-mesa0 and libgl1-mesa-dri for MUJOCO_GL=egl, or libosmesa6 for "
    "MUJOCO_GL=osmesa (allowed MUJOCO_GL values: egl, osmesa, glfw with a display)"
)


def run_model(
    folder: Path, algo: str, env_id: str, exp_id: int, load_best: bool, checkpoint: int | None
) -> Path | None:
    """The model of a run in ``folder`` as the zoo's enjoy finds it (``rl_zoo3.utils.get_model_path``: the latest
    run for ``exp_id`` 0, its final model, ``best_model.zip`` or ``rl_model_<N>_steps.zip``); None without runs."""
    from rl_zoo3.utils import EnvironmentName, get_latest_run_id, get_model_path

    env_name = EnvironmentName(env_id)
    if get_latest_run_id(str(folder / algo), env_name) == 0:
        return None
    if exp_id < 0 or (exp_id > 0 and not (folder / algo / f"{env_id}_{exp_id}").is_dir()):
        raise ConfigError(f"exp_id={exp_id} is invalid: no run {folder / algo / f'{env_id}_{exp_id}'}")
    try:
        _, path, _ = get_model_path(exp_id, str(folder), algo, env_name, load_best, checkpoint)  # type: ignore[arg-type]
    except ValueError as error:  # "No model found for <algo> on <env>, path: <the file it looked for>"
        what = "load_checkpoint" if checkpoint is not None else "load_best" if load_best else "model"
        missing = str(error).rsplit("path: ", 1)[-1]
        raise ConfigError(f"{what}={missing!r} is invalid: no such file") from None
    return Path(path)


def env_kwargs_of(run: Path, env_id: str) -> dict[str, Any]:
    config = run / env_id / "config.yml"
    if config.is_file():
        return dict(yaml.safe_load(config.read_text()).get("env_kwargs") or {})
    return {}


def annotate(frame: np.ndarray, text: str) -> np.ndarray:
    """The frame with ``text`` drawn in its top-left corner."""
    from PIL import Image, ImageDraw

    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image)
    draw.rectangle((4, 4, 8 + 7 * len(text), 20), fill=(0, 0, 0))
    draw.text((8, 6), text, fill=(255, 255, 255))
    return np.asarray(image)


def play(
    model: Any, env: Any, n_steps: int, seed: int, record: bool
) -> tuple[list[float], list[int], list[np.ndarray]]:
    """Run ``n_steps`` steps, as the zoo's enjoy does. Returns and lengths of the episodes that finished, frames."""
    returns: list[float] = []
    lengths: list[int] = []
    frames: list[np.ndarray] = []
    obs, _ = env.reset(seed=seed)
    episode_return, episode_length = 0.0, 0
    for _ in range(n_steps):
        action, _ = model.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, _ = env.step(action)
        episode_return += float(reward)
        episode_length += 1
        if record:
            frames.append(annotate(env.render(), f"episode {len(returns) + 1}  return {episode_return:8.1f}"))
        if terminated or truncated:
            returns.append(episode_return)
            lengths.append(episode_length)
            print(f"Episode {len(returns)}: return {episode_return:.1f}, length {episode_length}")
            episode_return, episode_length = 0.0, 0
            obs, _ = env.reset()
    if episode_length > 0:
        print(f"Unfinished episode: return {episode_return:.1f} after {episode_length} steps")
    return returns, lengths, frames


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m sb3_cheetah.enjoy", description=__doc__.split("\n")[0])
    p.add_argument("--algo", default="ddpg", choices=["ddpg"])
    p.add_argument("--env", default="HalfCheetah-v5")
    p.add_argument("--entry", default=None, help="which shipped model to play with no run (default: the env id)")
    p.add_argument("-f", "--folder", default="logs", help="log folder")
    p.add_argument("--exp-id", type=int, default=0, help="run number (0: the latest)")
    p.add_argument("-i", "--model", default=None, help="a model .zip to play instead of a run's")
    p.add_argument("--load-best", action="store_true", help="the run's best_model.zip")
    p.add_argument("--load-checkpoint", type=int, default=None, help="the run's rl_model_<STEPS>_steps.zip")
    p.add_argument("-n", "--n-timesteps", type=int, default=1000, help="steps to play (1000: one episode)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-render", action="store_true", help="do not open a window")
    p.add_argument("--record", default=None, help="write a video (.mp4 or .gif), rendered off-screen")
    p.add_argument("--fps", type=int, default=None, help="video frame rate (default: the env's render_fps)")
    p.add_argument("--camera", default="track", help="MuJoCo camera for --record ('' for the free camera)")
    return p


def shipped_summary(zip_path: Path) -> str:
    """What a shipped model is, from the provenance file beside it."""
    meta = zip_path.with_suffix(".yml")
    if not meta.is_file():
        return "no provenance file"
    info = (yaml.safe_load(meta.read_text()) or {}).get("provenance", {})
    what = info.get("setting", "a trained model")
    return f"{what}; seed {info.get('seed')}, final return {info.get('final_mean_return', float('nan')):,.0f}"


def resolve_model(args: argparse.Namespace) -> Path:
    if args.entry and not (MODELS_DIR / f"{args.entry}.zip").is_file():  # a typo is named, whatever else is found
        names = ", ".join(sorted(p.stem for p in MODELS_DIR.glob("*.zip")))
        raise ConfigError(f"entry={args.entry!r} is invalid: no shipped model of that name (shipped: {names})")
    if args.model:
        path = Path(args.model)
        if not path.is_file():
            raise ConfigError(f"model={args.model!r} is invalid: no such file")
        return path
    found = run_model(Path(args.folder), args.algo, args.env, args.exp_id, args.load_best, args.load_checkpoint)
    if found is not None:
        return found
    shipped = MODELS_DIR / f"{args.entry or args.env}.zip"
    if shipped.is_file():
        print(f"No run in {args.folder}/{args.algo}: playing the shipped model {shipped} ({shipped_summary(shipped)})")
        return shipped
    raise ConfigError(f"folder={args.folder!r} is invalid: no {args.algo}/{args.env}_<n> run in it (train one first)")


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.n_timesteps < 1:
            raise ConfigError(f"n_timesteps={args.n_timesteps} is invalid: an integer >= 1")
        if args.record and Path(args.record).suffix not in (".mp4", ".gif"):
            raise ConfigError(f"record={args.record!r} is invalid: a .mp4 or .gif file name")
        path = resolve_model(args)
    except ConfigError as error:
        fail(str(error))
    if args.record:
        os.environ.setdefault("MUJOCO_GL", "egl")
        os.environ.setdefault("EGL_LOG_LEVEL", "fatal")  # Mesa's loader warnings: the probe below names the cause
    import gymnasium as gym

    from sb3_cheetah.algorithm import PaperDDPG

    human = not args.no_render and not args.record and bool(os.environ.get("DISPLAY"))
    render_mode = "rgb_array" if args.record else "human" if human else None
    run = path.parent
    env_kwargs = env_kwargs_of(run, args.env)
    try:
        if args.record:  # the tracking camera keeps the cheetah in the frame, the wide floor under it
            env_kwargs = {**render_kwargs(args.env, args.camera), **env_kwargs}
        env = gym.make(args.env, render_mode=render_mode, **env_kwargs)
        if args.record:
            env.reset(seed=args.seed)
            env.render()
    except Exception as error:  # importing or starting the GL backend: say which packages fix it
        if not args.record:
            raise
        backend = os.environ.get("MUJOCO_GL", "")
        missing = missing_gl_packages(backend)
        sys.unraisablehook = lambda _: None  # the half-built viewer's __del__ would print a traceback at exit
        if missing:
            fail(
                f"MUJOCO_GL={backend!r}: off-screen rendering needs {', '.join(missing)} "
                f"(Debian: apt-get install {' '.join(missing)})"
            )
        fail(f"MUJOCO_GL={backend!r}: off-screen rendering failed ({type(error).__name__}); {GL_HELP}")
    try:
        model = PaperDDPG.load(path, device="cpu", env=env)  # SB3 checks that the spaces are the env's
    except Exception as error:  # a damaged or foreign zip, or a model of another environment
        env.close()
        reason = (str(error).splitlines() or [""])[0][:160]
        fail(f"model={str(path)!r} is invalid for {args.env}: it does not load ({type(error).__name__}: {reason})")
    print(f"Playing {path}")
    returns, _, frames = play(model, env, args.n_timesteps, args.seed, bool(args.record))
    env.close()
    if returns:
        print(f"Mean return {np.mean(returns):.1f} ± {np.std(returns):.1f} (sd over {len(returns)} episodes)")
    if args.record:
        fps = args.fps or frame_rate(env)
        written = write_video(frames, Path(args.record), fps)
        print(f"Video: {args.record} ({written} frames at {fps / (2 if args.record.endswith('.gif') else 1):g} fps)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
