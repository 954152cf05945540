"""Faults, from outside as a user meets them: signals in every phase, repeated resumes, a full disk, bad files,
URLs and flags. Nothing is lost, and every foreseeable failure is one line. The next fault found goes here."""

from __future__ import annotations

import importlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from sb3_cheetah.algorithm import PaperDDPG
from sb3_cheetah.checkpoints import model_path

# Small networks (the faults are of the files, not the updates): the default 400-300 take eight times as long.
SMALL = "policy_kwargs:{net_arch: [64, 64]}"
QUICK = [
    "--env",
    "Pendulum-v1",
    "-params",
    "learning_starts:200",
    "num_threads:1",
    SMALL,
    "--seed",
    "1",
    "--verbose",
    "0",
]


def train(tmp: Path, *args: str) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "sb3_cheetah.train", "-f", str(tmp / "logs"), *args]
    return subprocess.Popen(cmd, cwd=tmp, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def run_cli(tmp: Path, module: str, *args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", f"sb3_cheetah.{module}", *args]
    return subprocess.run(cmd, cwd=tmp, capture_output=True, text=True, timeout=timeout)


def wait_until(ready: object, timeout: float = 300) -> None:
    deadline = time.time() + timeout
    while not ready():  # type: ignore[operator]
        assert time.time() < deadline, "timed out"
        time.sleep(0.01)


def rows(run: Path) -> list[str]:
    path = run / "0.monitor.csv"
    return path.read_text().splitlines()[2:] if path.is_file() else []


def one_line(result: subprocess.CompletedProcess, status: int = 2) -> str:
    """The one-line error of a refused command (no traceback)."""
    assert result.returncode == status, (result.returncode, result.stderr[-2000:])
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr[-2000:]
    return lines[0]


# ---------------------------------------------------------------- signals in every phase
@pytest.mark.slow
def test_a_signal_during_the_last_periodic_evaluation_keeps_the_trained_model(tmp_path: Path) -> None:
    run = tmp_path / "logs" / "ddpg" / "Pendulum-v1_1"
    proc = train(tmp_path, *QUICK, "-n", "1000", "--eval-freq", "1000", "--eval-episodes", "40")
    wait_until(lambda: len(rows(run)) >= 5)  # step 1000's episode ended: the 40-episode evaluation is running
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 130 and "Traceback" not in err, err
    assert f"--resume {run}" in err and not (run / "final_eval.json").exists()
    assert PaperDDPG.load(run / "Pendulum-v1.zip", device="cpu").num_timesteps == 1000
    resumed = run_cli(tmp_path, "train", "--resume", str(run), "--final-eval-episodes", "2")
    assert resumed.returncode == 2  # a resume keeps the run's settings: the final evaluation is the run's own
    resumed = run_cli(tmp_path, "train", "--resume", str(run))
    assert resumed.returncode == 0, resumed.stderr
    assert "the final evaluation only" in resumed.stdout
    assert len(json.loads((run / "final_eval.json").read_text())["returns"]) == 10
    again = run_cli(tmp_path, "train", "--resume", str(run))
    assert "the run is complete" in one_line(again)


@pytest.mark.slow
def test_ctrl_c_during_the_final_evaluation_is_one_line_and_resumable(tmp_path: Path) -> None:
    run = tmp_path / "logs" / "ddpg" / "Pendulum-v1_1"
    proc = train(tmp_path, *QUICK, "-n", "600", "--eval-freq", "-1", "--final-eval-episodes", "50")
    wait_until(lambda: (run / "Pendulum-v1.zip").is_file())  # saved: the final evaluation runs
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err
    assert [line for line in err.splitlines() if line.strip()] == [
        f"Interrupted after training: the trained model is {run}/Pendulum-v1.zip; the final evaluation runs with: "
        f"python -m sb3_cheetah.train --resume {run}"
    ]
    assert not (run / "final_eval.json").exists()
    resumed = run_cli(tmp_path, "train", "--resume", str(run))
    assert resumed.returncode == 0, resumed.stderr
    assert len(json.loads((run / "final_eval.json").read_text())["returns"]) == 50


@pytest.mark.slow
def test_an_interrupt_names_the_step_of_its_checkpoint(tmp_path: Path) -> None:
    run = tmp_path / "logs" / "ddpg" / "Pendulum-v1_1"
    proc = train(tmp_path, *QUICK, "-n", "20000", "--eval-freq", "-1")
    wait_until(lambda: len(rows(run)) >= 3)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 143
    (steps,) = [int(p.name.split("_")[2]) for p in run.glob("rl_model_*_steps.zip")]
    assert f"Interrupted at step {steps}: checkpoint {model_path(run, steps)}." in err


# ---------------------------------------------------------------- repeated resumes: one history
def kill_when(proc: subprocess.Popen, ready: object) -> None:
    wait_until(ready)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)


@pytest.mark.slow
def test_two_resumes_after_kill_9_keep_one_history_in_monitor_tensorboard_and_evaluations(tmp_path: Path) -> None:
    run = tmp_path / "logs" / "ddpg" / "Pendulum-v1_1"
    base = [*QUICK, "-n", "4000", "--save-freq", "500", "--eval-freq", "1000", "--eval-episodes", "2"]
    # Killed between the checkpoints of 1500 and 2000: the episode in progress at 1500 is in no file.
    kill_when(train(tmp_path, *base), lambda: model_path(run, 1500).is_file())
    # Resumed at 1500 (its episodes end at 1700, 1900, ...), killed after the episode ending at 3100: checkpoint 3000.
    second = subprocess.Popen([sys.executable, "-m", "sb3_cheetah.train", "--resume", str(run)], cwd=tmp_path)
    kill_when(second, lambda: len(rows(run)) >= 15)
    assert model_path(run, 3000).is_file() and not model_path(run, 3500).is_file()
    resumed = run_cli(tmp_path, "train", "--resume", str(run))
    assert resumed.returncode == 0, resumed.stderr
    # 7 episodes before 1500, 7 from 1500 to 2900, 5 from 3000 to 4000: the one ending at 3100 only once.
    (folder,) = run.glob("DDPG_*")  # one TensorBoard run: a resume writes on in it
    tb = EventAccumulator(str(folder), size_guidance={"scalars": 0}).Reload()
    episodes = [e.step for e in tb.Scalars("rollout/episode_return")]
    assert len(rows(run)) == len(episodes) == 19
    # The evaluations logged at a checkpoint's own step (2000 before the first kill, 3000 before the second) stay.
    with np.load(run / "evaluations.npz") as data:
        assert data["timesteps"].tolist() == [1000, 2000, 3000, 4000]
    assert [e.step for e in tb.Scalars("eval/mean_reward")] == [1000, 2000, 3000, 4000]


@pytest.mark.slow
def test_resume_with_n_extends_the_run_and_other_settings_are_refused(tmp_path: Path) -> None:
    run = tmp_path / "logs" / "ddpg" / "Pendulum-v1_1"
    kill_when(train(tmp_path, *QUICK, "-n", "1500", "--save-freq", "500"), lambda: model_path(run, 500).is_file())
    for flags in (["--seed", "5"], ["-params", "learning_rate:0.5"], ["--env", "HalfCheetah-v5"]):
        assert "is invalid with --resume" in one_line(run_cli(tmp_path, "train", "--resume", str(run), *flags))
    # The first command repeated with --resume is no change: it resumes (here to a longer total).
    short = run_cli(tmp_path, "train", "--resume", str(run), "-n", "400")
    assert "n_timesteps=400 is invalid with --resume" in one_line(short)
    longer = run_cli(tmp_path, "train", "-f", str(tmp_path / "logs"), *QUICK, "--resume", str(run), "-n", "2000")
    assert longer.returncode == 0, longer.stderr
    assert PaperDDPG.load(run / "Pendulum-v1.zip", device="cpu").num_timesteps == 2000


@pytest.mark.slow
def test_a_damaged_file_stops_a_resume_before_anything_is_cut(tmp_path: Path) -> None:
    run = tmp_path / "logs" / "ddpg" / "Pendulum-v1_1"
    args = [*QUICK, "-n", "3000", "--save-freq", "500", "--eval-freq", "500", "--eval-episodes", "1"]
    kill_when(train(tmp_path, *args), lambda: model_path(run, 1500).is_file() and len(rows(run)) >= 9)
    monitor = (run / "0.monitor.csv").read_text()
    (run / "evaluations.npz").write_bytes(b"not a zip")
    line = one_line(run_cli(tmp_path, "train", "--resume", str(run)))
    assert "evaluations.npz is damaged" in line
    assert (run / "0.monitor.csv").read_text() == monitor  # nothing cut
    # A damaged buffer is named as the buffer, and the older checkpoint is used.
    (run / "evaluations.npz").unlink()
    newest = max(int(p.name.split("_")[2]) for p in run.glob("rl_model_*_steps.zip"))
    (run / f"rl_model_replay_buffer_{newest}_steps.pkl").write_bytes(b"garbage")
    resumed = run_cli(tmp_path, "train", "--resume", str(run))
    assert resumed.returncode == 0, resumed.stderr
    assert f"checkpoint rl_model_replay_buffer_{newest}_steps.pkl is damaged" in resumed.stderr


# ---------------------------------------------------------------- a full disk
@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Path]:
    """A 16 MB tmpfs (as root: CI runs as root)."""
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a tmpfs needs root")
    disk = tmp_path / "disk"
    disk.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=16m", "tmpfs", str(disk)], capture_output=True)
    if mounted.returncode != 0:  # a container without the capability to mount
        pytest.skip(f"mount -t tmpfs failed: {mounted.stderr.decode().strip()}")
    try:
        yield disk
    finally:
        subprocess.run(["umount", "-l", str(disk)], check=False)


def fill(disk: Path) -> None:
    fd = os.open(disk / "filler", os.O_WRONLY | os.O_CREAT)
    try:
        while os.write(fd, b"\0" * 65536):
            pass
    except OSError:
        pass  # full
    finally:
        os.close(fd)


@pytest.mark.slow
def test_a_full_disk_is_one_line_and_leaves_every_file_whole(small_disk: Path) -> None:
    run = small_disk / "logs" / "ddpg" / "Pendulum-v1_1"
    args = [*QUICK, "-n", "20000", "--eval-freq", "300", "--eval-episodes", "1"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "sb3_cheetah.train", "-f", str(small_disk / "logs"), *args],
        cwd=small_disk,
        stderr=subprocess.PIPE,
        text=True,
    )
    wait_until(lambda: (run / "best_model.zip").is_file() and (run / "evaluations.npz").is_file())
    fill(small_disk)  # from here every write fails: the next evaluation's files, checkpoints, logs
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 1, err
    lines = [line for line in err.splitlines() if line.strip() and "Warning" not in line and "warn(" not in line]
    assert len(lines) == 1 and "No space left on device" in lines[0] and f"--resume {run}" in lines[0], err
    (small_disk / "filler").unlink()
    PaperDDPG.load(run / "best_model.zip", device="cpu")  # the previous best, whole
    with np.load(run / "evaluations.npz") as data:
        assert len(data["timesteps"]) >= 1
    assert not [p for p in run.rglob("*") if ".tmp" in p.name or p.parent.name == ".staging"]


# ---------------------------------------------------------------- run folders
def test_a_run_folder_taken_meanwhile_is_not_shared(tmp_path: Path) -> None:
    from sb3_cheetah.train import PaperExperimentManager

    logs = tmp_path / "logs"
    # Another run takes Pendulum-v1_1 after this one has chosen it: this one takes the next number.
    (logs / "ddpg").mkdir(parents=True)
    os.mkdir(logs / "ddpg" / "Pendulum-v1_1")
    manager = PaperExperimentManager.__new__(PaperExperimentManager)  # the folder it chose, as __init__ sets it
    manager.log_path, manager.env_name, manager.uuid_str = f"{logs}/ddpg/", "Pendulum-v1", ""  # type: ignore[assignment]
    manager.save_path = f"{logs}/ddpg/Pendulum-v1_1"
    manager.params_path = f"{manager.save_path}/Pendulum-v1"
    manager.tensorboard_log = manager.save_path
    manager.claim_run_folder()
    assert manager.save_path.endswith("Pendulum-v1_2") and manager.tensorboard_log == manager.save_path
    assert Path(manager.save_path).is_dir()


# ---------------------------------------------------------------- one line for every bad file, URL or flag
@pytest.fixture(scope="module")
def killed_once(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A run killed after its first checkpoint (trained once per test process)."""
    tmp = tmp_path_factory.mktemp("killed")
    run = tmp / "logs" / "ddpg" / "Pendulum-v1_1"
    kill_when(train(tmp, *QUICK, "-n", "3000", "--save-freq", "400"), lambda: model_path(run, 400).is_file())
    return tmp


@pytest.fixture
def killed_run(killed_once: Path, tmp_path: Path) -> Path:
    """A copy of :func:`killed_once`'s run folder for one test to damage."""
    shutil.copytree(killed_once / "logs", tmp_path / "logs")
    return tmp_path / "logs" / "ddpg" / "Pendulum-v1_1"


GARBAGE = bytes(range(256)) * 4


@pytest.mark.slow
@pytest.mark.parametrize(
    ("file", "text", "said"),
    [
        ("config.yml", GARBAGE, "not readable text"),
        ("args.yml", GARBAGE, "not readable text"),
        ("args.yml", b"a: [b\n  c: {", "not YAML"),
        ("args.yml", b"n_timesteps: abc\n", "n_timesteps='abc', not a int"),
        ("args.yml", b"seed: abc\n", "seed='abc'"),
        ("args.yml", b"hyperparams: [17]\n", "hyperparams=[17], not a list"),
    ],
)
def test_a_garbage_run_file_is_one_line(killed_run: Path, file: str, text: bytes, said: str) -> None:
    path = killed_run / "Pendulum-v1" / file
    if file == "args.yml" and not text.startswith(GARBAGE[:4]) and b"[b" not in text:
        kept = path.read_text()
        text = kept.encode() + b"\n" + text  # the run's own arguments, one of them broken (the last key wins)
    path.write_bytes(text)
    line = one_line(run_cli(killed_run.parents[2], "train", "--resume", str(killed_run)))
    assert said in line and file in line


@pytest.mark.slow
def test_a_run_this_version_cannot_read_names_the_version_that_wrote_it(killed_run: Path) -> None:
    config = killed_run / "Pendulum-v1" / "config.yml"
    config.write_text(config.read_text() + "a_setting_of_another_version: 1\n")
    line = one_line(run_cli(killed_run.parents[2], "train", "--resume", str(killed_run)))
    assert "this version cannot read its config.yml" in line and "written by code version" in line


@pytest.mark.parametrize(
    ("module", "args", "said"),
    [
        ("train", ["-conf", "GARBAGE"], "conf_file="),
        ("train", ["--env", "Pendulum-v1", "-params", "env_kwargs:{foo: 1}"], "env_kwargs={'foo': 1} is invalid"),
        ("train", ["--env", "CartPole-v1", "--entry", "Pendulum-v1"], "continuous (Box) action space"),
        ("train", ["-params", "env_kwargs:{xml_file: /nonexistent.xml}"], "could not be built"),
        ("train", ["--env", "CarRacing-v3", "--entry", "Pendulum-v1"], "env='CarRacing-v3' with env_kwargs={}"),
        ("train", ["--seed", "99999999999"], "seed=99999999999 is invalid"),
        ("train", ["--device", "cuda"], "device='cuda' is invalid here"),
        ("sweep", ["--table", "gamma", "--storage", "foo://bar"], "storage='foo://bar' is invalid"),
        ("sweep", ["--table", "gamma", "--storage", "not-a-url"], "storage='not-a-url' is invalid"),
        ("sweep", ["--table", "gamma", "--storage", "sqlite:////nonexistent/dir/x.db"], "storage="),
        ("sweep", ["--table", "gamma", "--storage", "postgresql+psycopg2://u:p@127.0.0.1:9/x"], "storage="),
        ("sweep", ["--table", "gamma", "--experiments", "missing.yml"], "experiments='missing.yml' is invalid"),
        ("sweep", ["--table", "gamma", "--plan", "--rate", "0"], "rate=0.0 is invalid"),
        ("sweep", ["--table", "gamma", "--plan", "--rate", "-1"], "rate=-1.0 is invalid"),
        ("sweep", ["--table", "gamma", "-n", "-5"], "n_timesteps=-5 is invalid"),
        ("sweep", ["--table", "gamma", "-n", "0"], "n_timesteps=0 is invalid"),
        ("tune", ["--enqueue", "GARBAGE"], "enqueue='GARBAGE' is invalid"),
        ("tune", ["--enqueue", "missing.yml"], "enqueue='missing.yml' is invalid"),
        ("report", ["--ledger", "missing-folder"], "ledger='missing-folder' is invalid"),
        ("report", ["--storage", "foo://bar"], "storage='foo://bar' is invalid"),
        ("enjoy", ["-i", "corrupt.zip", "--no-render", "-n", "10"], "corrupt.zip"),
        ("enjoy", ["--env", "HalfCheetah-v5", "-i", "PENDULUM", "--no-render", "-n", "10"], "invalid for HalfCheetah"),
    ],
)
def test_bad_input_is_one_line_and_writes_nothing(
    tmp_path: Path, monkeypatch, capsys, module: str, args: list[str], said: str
) -> None:
    """Each command's ``main`` in this process (as ``python -m`` calls it; one subprocess a command below)."""
    if "--device" in args and __import__("torch").cuda.is_available():
        pytest.skip("this machine has a GPU")
    args = bad_input_folder(tmp_path, args)
    before = sorted(p.name for p in tmp_path.iterdir())
    monkeypatch.chdir(tmp_path)
    try:
        status = importlib.import_module(f"sb3_cheetah.{module}").main(args)
    except SystemExit as exit_info:  # argparse's own refusals exit
        status = exit_info.code
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert status == 2 and len(lines) == 1 and said in lines[0], (status, err[-2000:])
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written


def bad_input_folder(tmp_path: Path, args: list[str]) -> list[str]:
    """The files the bad inputs name: garbage, a damaged zip, a real model of another environment."""
    (tmp_path / "GARBAGE").write_bytes(GARBAGE)
    (tmp_path / "corrupt.zip").write_bytes(b"PK\x03\x04 not really")
    if "PENDULUM" in args:
        model = PaperDDPG("MlpPolicy", "Pendulum-v1", learning_starts=10, policy_kwargs={"net_arch": [8]})
        model.save(tmp_path / "pendulum.zip")
    return [a.replace("PENDULUM", "pendulum.zip") for a in args]


@pytest.mark.parametrize(
    ("module", "args", "said"),
    [
        ("sweep", ["--table", "gamma", "--storage", "foo://bar"], "storage='foo://bar' is invalid"),
        ("tune", ["--enqueue", "GARBAGE"], "enqueue='GARBAGE' is invalid"),
        ("report", ["--ledger", "missing-folder"], "ledger='missing-folder' is invalid"),
        ("enjoy", ["--env", "HalfCheetah-v5", "-i", "PENDULUM", "--no-render", "-n", "10"], "invalid for HalfCheetah"),
    ],
)
def test_bad_input_as_a_user_sees_it_from_each_command(tmp_path: Path, module: str, args: list[str], said: str) -> None:
    """``python -m sb3_cheetah.<command>``: one line, no traceback, status 2, nothing written (train's:
    ``test_train.py``)."""
    args = bad_input_folder(tmp_path, args)
    before = sorted(p.name for p in tmp_path.iterdir())
    line = one_line(run_cli(tmp_path, module, *args))
    assert said in line, line
    assert sorted(p.name for p in tmp_path.iterdir()) == before
