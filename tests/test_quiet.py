"""A quiet terminal and a clean folder: MuJoCo's warnings go through Python's, without the known noise."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

MAKE_ENV = "import sb3_cheetah, gymnasium as gym\ne = gym.make('HalfCheetah-v5'); e.reset(seed=0); e.close()\n"
UNSTABLE = (
    "import sb3_cheetah, mujoco, numpy as np\n"
    'm = mujoco.MjModel.from_xml_string(\'<mujoco><worldbody><body><freejoint/><geom size="0.1"/></body>'
    "</worldbody></mujoco>')\n"
    "d = mujoco.MjData(m); d.qpos[0] = np.nan; mujoco.mj_step(m, d)\n"
)


def run(code: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=cwd, timeout=120)


def test_making_the_env_prints_nothing_and_writes_no_log_file(tmp_path: Path) -> None:
    result = run(MAKE_ENV, tmp_path)
    assert result.returncode == 0, result.stderr
    assert "settotalmass" not in result.stderr
    assert list(tmp_path.iterdir()) == []  # no MUJOCO_LOG.TXT


def test_other_mujoco_warnings_are_still_shown(tmp_path: Path) -> None:
    result = run(UNSTABLE, tmp_path)
    assert result.returncode == 0, result.stderr
    assert "MujocoWarning: MuJoCo: Nan, Inf or huge value in QPOS" in result.stderr
    assert list(tmp_path.iterdir()) == []


def test_a_trial_ended_by_ctrl_c_is_one_line_and_a_fault_keeps_its_traceback() -> None:
    import io
    import logging

    import optuna
    import pytest

    from sb3_cheetah.private import quiet_interrupted_trials

    def interrupted(trial: optuna.Trial) -> float:
        raise KeyboardInterrupt

    def faulty(trial: optuna.Trial) -> float:
        raise ValueError("a fault")

    # What Optuna's own handler prints, read from a handler of ours beside it (its stream is bound at its creation)
    said = io.StringIO()
    handler = logging.StreamHandler(said)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    logging.getLogger("optuna").addHandler(handler)
    try:
        quiet_interrupted_trials()
        study = optuna.create_study()
        with pytest.raises(KeyboardInterrupt):
            study.optimize(interrupted, n_trials=1)
        assert "Trial 0 failed" in said.getvalue() and "Traceback" not in said.getvalue()
        study.optimize(faulty, n_trials=1, catch=(ValueError,))
        assert "Traceback" in said.getvalue()
    finally:
        logging.getLogger("optuna").removeHandler(handler)
