"""The benchmark's contract: its child measurement, the peers' rate arithmetic, the load and the input checks
(no timing thresholds here)."""

from __future__ import annotations

import importlib.metadata
import json
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch as th

from sb3_cheetah import bench, machine, shipping, threads


@pytest.mark.slow
def test_child_run_windows_and_overall_rate_agree() -> None:
    run = bench.child_run("fast", "paper", steps=30, learning_starts=50, warmup=10, chunks=3, threads=1)
    assert len(run["chunks"]) == 3 and all(r > 0 for r in run["chunks"])
    # 90 steps over the sum of three window times: with window rates r_i that is 3 / Σ (1 / r_i)
    assert run["steps_per_s"] == pytest.approx(3 / sum(1 / r for r in run["chunks"]), rel=1e-9)
    # what was timed: one update per step after the 50 random ones, the 10 warm-up steps' and the 90 timed ones'
    assert run["updates"] == 10 + 90


@pytest.mark.slow
@pytest.mark.parametrize(("variant", "native"), [("fast", True), ("fast-py", False)])
def test_fast_py_measures_the_python_step_and_fast_the_cpp_one(variant: str, native: bool) -> None:
    """The child process as the bench runs it: ``fast-py`` turns the C++ step off before the model exists."""
    run = bench.child_run(variant, "cleanrl", steps=20, learning_starts=300, warmup=5)
    assert run["native"] is native and run["threads"] >= 1


@pytest.mark.slow
def test_same_process_rounds_find_what_the_previous_variant_left() -> None:
    args = bench.build_parser().parse_args(
        ["--same-process", "--variants", "stock", "fast", "--rounds", "2", "--steps", "20", "--warmup", "0"]
    )
    args.learning_starts = 30
    runs = bench.same_process_run(args, "paper")
    assert [len(runs["stock"]), len(runs["fast"])] == [2, 2]
    first_stock, second_stock = runs["stock"]
    # a fresh interpreter keeps denormals; PaperDDPG's first learn sets one thread (batch 32) and flush-denormal,
    # process-wide, so the stock round after it runs with both
    fresh = subprocess.run([sys.executable, "-c", "import torch; print(torch.get_num_threads())"], capture_output=True)
    assert first_stock["ftz_found"] is False and first_stock["threads_found"] == int(fresh.stdout)
    assert second_stock["ftz_found"] is True and second_stock["threads_found"] == 1
    assert all(r["steps_per_s"] > 0 for rs in runs.values() for r in rs)


@pytest.mark.slow
def test_a_whole_run_counts_its_random_steps_and_evaluations() -> None:
    # 300 steps, all random (learning starts at 1,000), then the final 10-episode evaluation: 10,000 more
    # environment steps with action selection, so the whole run is far slower per training step than 300
    # random steps alone (which take a fraction of a second).
    run = bench.child_run("fast", "paper", steps=1, learning_starts=1000, warmup=0, threads=1, whole=300)
    assert run["steps_per_s"] == pytest.approx(300 / run["seconds"])
    assert run["evaluation_steps"] == 10 * 1000 and run["updates"] == 0  # the final evaluation, no periodic one


def test_learning_rate_from_cleanrls_cumulative_sps_prints() -> None:
    # 1,000 random steps at 1,000 steps/s (1 s), then learning at 200 steps/s: at step s the elapsed time is
    # 1 + (s - 1000) / 200 and CleanRL prints int(s / t) every 100 steps.
    prints = [(s, int(s / (1 + (s - 1000) / 200))) for s in range(1100, 4001, 100)]
    assert bench.learning_rate_from_sps(prints, 2000, 4000) == pytest.approx(200, rel=0.01)
    with pytest.raises(RuntimeError, match="no SPS lines"):
        bench.learning_rate_from_sps(prints, 5000, 6000)


def test_busy_processes_run_during_the_block_and_are_gone_after() -> None:
    with bench.busy_processes(1):
        children = subprocess.run(["pgrep", "-f", "sb3_cheetah: busy"], capture_output=True, text=True).stdout.split()
        assert len(children) >= 1
    after = subprocess.run(["pgrep", "-f", "sb3_cheetah: busy"], capture_output=True, text=True).stdout.split()
    assert not set(children) & set(after)


def test_a_busy_program_ends_with_the_process_that_started_it() -> None:
    """Killed with SIGKILL (no ``finally`` runs), a benchmark's or a test's busy programs stop by themselves."""
    code = f"import subprocess; p = subprocess.Popen({bench.busy_command()!r}); print(p.pid, flush=True)"
    parent = subprocess.Popen([sys.executable, "-c", code + "; import time; time.sleep(60)"], stdout=subprocess.PIPE)
    assert parent.stdout is not None
    child = int(parent.stdout.readline())
    time.sleep(0.5)
    assert Path(f"/proc/{child}").exists()  # spinning while its parent lives
    parent.kill()
    parent.wait()
    deadline = time.monotonic() + 10
    while Path(f"/proc/{child}/stat").exists() and Path(f"/proc/{child}/stat").read_text().split()[2] != "Z":
        assert time.monotonic() < deadline, "the busy program outlived its parent"
        time.sleep(0.05)


def test_busy_processes_that_arrive_later_start_after_their_delay_and_are_gone_after() -> None:
    def busy() -> set[str]:
        return set(subprocess.run(["pgrep", "-f", "sb3_cheetah: busy"], capture_output=True, text=True).stdout.split())

    before = busy()
    with bench.busy_processes(2, after=1.0):
        assert busy() == before  # not yet
        deadline = time.monotonic() + 30
        while len(busy() - before) < 2 and time.monotonic() < deadline:
            time.sleep(0.1)
        arrived = busy() - before
        assert len(arrived) == 2
    assert not arrived & busy()


@pytest.mark.parametrize(
    ("flag", "value"),
    [
        ("--steps", "0"),
        ("--warmup", "-1"),
        ("--threads", "0"),
        ("--load", "-1"),
        ("--whole", "-5"),
        ("--device", "tpu"),
        ("--same-process --variants", "cleanrl-jax"),
        ("--variants", "fast:NO_SUCH=1"),
        ("--variants", "stock:RECHOOSE_EVERY=10"),
        ("--variants", "fast:RECHOOSE_EVERY=0"),
        ("--load-after", "5"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(flag: str, value: str) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "sb3_cheetah.bench", *flag.split(), value], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    setting = flag.split()[-1].lstrip("-").replace("-", "_")
    assert len(lines) == 1 and setting in lines[0] and value in lines[0]


@pytest.mark.skipif(th.cuda.is_available(), reason="a GPU is present")
def test_cuda_without_a_gpu_is_one_line() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "sb3_cheetah.bench", "--device", "cuda"], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1
    assert "no CUDA GPU" in result.stderr


def test_peers_need_a_cleanrl_checkout(tmp_path) -> None:
    cmd = [sys.executable, "-m", "sb3_cheetah.bench", "--variants", "cleanrl-jax", "--cleanrl", str(tmp_path)]
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and "cleanrl" in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_table_medians_and_per_round_ratios() -> None:
    args = bench.build_parser().parse_args(["--variants", "stock", "fast"])
    runs = {
        "stock": [{"steps_per_s": 100.0}, {"steps_per_s": 200.0}],
        "fast": [{"steps_per_s": 300.0}, {"steps_per_s": 500.0}],
    }
    rows = bench.table(args.variants, {"settings": {"paper": {"batch_size": 32, "runs": runs}}})
    # medians 150 and 400; per-round ratios 3.0 and 2.5
    assert rows[-1] == "| paper | 32 | 150 [100–200] | 400 [300–500] | 2.75× [2.50–3.00] |"


@pytest.mark.slow
def test_against_runs_each_variant_from_the_other_checkout_too_and_the_page_shows_the_record(tmp_path: Path) -> None:
    """Before and after a change in one alternating run (the other checkout's package is what its rounds import),
    recorded with --json, and the page written from the record."""
    other = tmp_path / "other"
    shutil.copytree(Path(bench.__file__).parent, other / "sb3_cheetah")  # a checkout without git: its version
    argv = ["--settings", "paper", "--variants", "fast", "--rounds", "2", "--steps", "20", "--learning-starts", "30"]
    argv += ["--warmup", "0", "--against", str(other), "--json", str(tmp_path / "ab.json")]
    assert bench.main(argv) == 0
    record = json.loads((tmp_path / "ab.json").read_text())
    runs, version = record["settings"]["paper"]["runs"], f"sb3_cheetah {importlib.metadata.version('sb3_cheetah')}"
    assert record["against"] == version and set(runs) == {"fast", f"fast@{version}"}
    assert {r["package"] for r in runs[f"fast@{version}"]} == {version}
    assert {r["package"] for r in runs["fast"]} == {shipping.code_version()}
    assert record["command"].startswith("python") and record["cpu"] == machine.cpu_kind()
    # the page, from the record alone: its CPU kind's section, this record's table with the medians and ratios
    page = tmp_path / "benchmarks.md"
    assert bench.main(["--page", str(page), "--records", str(tmp_path)]) == 0
    text = page.read_text()
    assert f"## {machine.kind_text(record['cpu'])}" in text and "### the learning phase, idle (`ab`)" in text
    rates = {v: [r["steps_per_s"] for r in rs] for v, rs in runs.items()}
    ratios = [a / b for a, b in zip(rates["fast"], rates[f"fast@{version}"], strict=True)]
    row = f"| paper | 32 | {bench.spread(rates['fast'])} | {bench.spread(rates[f'fast@{version}'])} | "
    ratio = f"{statistics.median(ratios):.2f}× [{min(ratios):.2f}–{max(ratios):.2f}]"
    assert row + f"– | {ratio} |" in text  # no stock variant ran: its ratio is a dash
    assert "alternating with this version's round by round" in text
    with pytest.raises(SystemExit) as exit_info:
        bench.main(["--page", str(page), "--records", str(tmp_path / "none")])
    assert exit_info.value.code == 2


@pytest.mark.slow
def test_a_constant_variant_builds_its_model_with_that_constant(monkeypatch) -> None:
    """``fast:NAME=VALUE``: the child sets the constant before the model exists, and its update reads it. Here the
    C++ update's own threads are turned off at batch 32, so it runs on one torch thread where it would take two."""
    assert bench.split_variant("fast:OWN_THREADS_BELOW=16,stall_window=128") == (
        "fast",
        {"OWN_THREADS_BELOW": 16.0, "stall_window": 128.0},
    )
    monkeypatch.setattr(threads, "OWN_THREADS_BELOW", threads.OWN_THREADS_BELOW)  # restored after the test
    monkeypatch.setitem(threads.CPP_TIMING, "stall_window", threads.CPP_TIMING["stall_window"])
    threads.set_constants({"OWN_THREADS_BELOW": 16, "stall_window": 128})
    assert threads.OWN_THREADS_BELOW == 16 and threads.CPP_TIMING["stall_window"] == 128
    model = bench.make_model("fast", "paper", learning_starts=50)
    model.learn(60)
    assert model._fast_update.native_applies() and not model._fast_update.own_threads(32)
    run = bench.child_run("fast:OWN_THREADS_BELOW=16", "paper", steps=20, learning_starts=50, warmup=5)
    assert run["threads"] == 1  # batch 32 x 1: torch's second thread does not pay (TWO_THREADS_FROM)


def test_a_constant_variants_ratio_is_the_packages_value_over_that_one() -> None:
    runs = {
        "fast": [{"steps_per_s": 300.0}, {"steps_per_s": 500.0}],
        "fast:RECHOOSE_EVERY=1000": [{"steps_per_s": 100.0}] * 2,
    }
    rows = bench.table(["fast", "fast:RECHOOSE_EVERY=1000"], {"settings": {"paper": {"batch_size": 32, "runs": runs}}})
    assert rows[0].endswith("| fast/stock | fast/fast:RECHOOSE_EVERY=1000 |")
    assert rows[-1] == "| paper | 32 | 400 [300–500] | 100 [100–100] | – | 4.00× [3.00–5.00] |"


def test_two_versions_ratio_is_the_geometric_mean_over_rounds_with_its_interval() -> None:
    runs = {"fast": [{"steps_per_s": 220.0}, {"steps_per_s": 110.0}, {"steps_per_s": 330.0}]}
    runs["fast@abc"] = [{"steps_per_s": r["steps_per_s"] / 1.1} for r in runs["fast"]]  # 1.1x in every round
    record = {"against": "abc", "settings": {"paper": {"batch_size": 32, "runs": runs}}}
    assert bench.versions_text(["fast", "fast@abc"], record).endswith("paper 1.100× [1.100–1.100] (3 rounds).")
    factors = (2.0, 0.5, 1.0)
    runs["fast@abc"] = [{"steps_per_s": r["steps_per_s"] * f} for r, f in zip(runs["fast"], factors, strict=True)]
    assert "paper 1.000× [" in bench.versions_text(["fast", "fast@abc"], record)  # 1/2, 2 and 1: their geometric mean


@pytest.mark.parametrize("variant", ["stock", "fast"])
def test_a_setting_with_its_own_critic_builds_that_critic_and_the_actor_it_names(variant: str) -> None:
    """``crossq-delay3-512``: the actor 400-300, the critic 512-512, on both update paths; the page says so."""
    model = bench.make_model(variant, "crossq-delay3-512", learning_starts=50)
    widths = {
        name: [m.out_features for m in net.modules() if isinstance(m, th.nn.Linear)]
        for name, net in (("actor", model.actor), ("critic", model.critic))
    }
    assert widths == {"actor": [400, 300, 6], "critic": [512, 512, 1]}
    assert "400-300 actor, 512-512 critic networks" in bench.setting_text("crossq-delay3-512")
