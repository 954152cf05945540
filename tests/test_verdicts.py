"""The verdict rule (sb3_cheetah.verdict): its exact test, its decisions, and its error rate by simulation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from sb3_cheetah import verdict as v

RULE = v.Rule(alpha=0.05, looks=4, margin=1000.0)


@pytest.mark.parametrize(("n", "m"), [(3, 3), (5, 5), (3, 8), (10, 10), (20, 20), (20, 5)])
def test_exact_p_value_is_scipys(n: int, m: int) -> None:
    rng = np.random.default_rng(n * 100 + m)
    for _ in range(20):
        a, b = rng.normal(rng.normal(0, 0.7), 1.0, n), rng.normal(0, 1.0, m)
        expected = stats.mannwhitneyu(a, b, alternative="greater", method="exact").pvalue
        assert v.p_greater(a, b) == pytest.approx(expected, rel=1e-12)


def test_ties_take_the_normal_approximation() -> None:
    a, b = [1.0, 2.0, 2.0, 3.0], [2.0, 0.0, 1.0]
    expected = stats.mannwhitneyu(a, b, alternative="greater", method="asymptotic").pvalue
    assert v.p_greater(a, b) == pytest.approx(expected)


def _permutation_p(blocks_a: list[list[float]], blocks_b: list[list[float]]) -> float:
    """P(sum of the blocks' U >= observed) over every relabelling within each block: the definition, by brute force."""
    import itertools

    def u(x: list[float], y: list[float]) -> float:
        return sum((xi > yi) + 0.5 * (xi == yi) for xi in x for yi in y)

    per_block = []
    for x, y in zip(blocks_a, blocks_b, strict=True):
        values = x + y
        per_block.append(
            [
                u([values[i] for i in c], [values[i] for i in range(len(values)) if i not in c])
                for c in itertools.combinations(range(len(values)), len(x))
            ]
        )
    observed = sum(u(x, y) for x, y in zip(blocks_a, blocks_b, strict=True))
    sums = [sum(c) for c in itertools.product(*per_block)]
    return sum(t >= observed - 1e-9 for t in sums) / len(sums)


def test_a_test_stratified_by_block_is_the_permutation_test_within_blocks() -> None:
    rng = np.random.default_rng(7)
    for sizes in [((3, 4), (4, 3)), ((5, 5), (2, 3)), ((4, 2), (3, 3), (2, 2))]:
        for _ in range(5):
            a = [list(rng.normal(0.5, 1.0, n)) for n, _ in sizes]
            b = [list(rng.normal(0.0, 1.0, m) + 10.0 * k) for k, (_, m) in enumerate(sizes)]  # blocks far apart
            assert v.p_greater(a, b) == pytest.approx(_permutation_p(a, b), rel=1e-9)
    # one block is the test as first written; a block where a row has no run adds nothing
    x, y = list(rng.normal(0, 1, 5)), list(rng.normal(0, 1, 5))
    assert v.p_greater([x], [y]) == v.p_greater(x, y)
    assert v.p_greater([x, [1.0, 2.0]], [y, []]) == v.p_greater(x, y)


def test_ties_over_blocks_take_the_normal_approximation_of_the_summed_statistic() -> None:
    rng = np.random.default_rng(3)
    a = [list(np.round(rng.normal(0.3, 1.0, 8), 0)), list(np.round(rng.normal(5.3, 1.0, 8), 0))]
    b = [list(np.round(rng.normal(0.0, 1.0, 8), 0)), list(np.round(rng.normal(5.0, 1.0, 8), 0))]
    # 10 against 10 over two blocks (rounded: ties): the normal approximation within a few hundredths of the tail
    exact = _permutation_p([a[0][:5], a[1][:5]], [b[0][:5], b[1][:5]])
    assert v.p_greater([a[0][:5], a[1][:5]], [b[0][:5], b[1][:5]]) == pytest.approx(exact, abs=0.03)


def test_three_seeds_cannot_decide_anything() -> None:
    # The smallest exact one-sided p at 3 vs 3 is 1/20 = 0.05 > 0.0125: no verdict at all, however far apart.
    assert v.p_greater([10.0, 11.0, 12.0], [0.0, 1.0, 2.0]) == pytest.approx(1 / 20)
    assert v.verdict("better", [10e3, 11e3, 12e3], [[0.0, 1.0, 2.0]], RULE) == v.OPEN


def test_decisions() -> None:
    high, low = list(np.linspace(4000, 5000, 5)), list(np.linspace(0, 1000, 5))
    assert v.verdict("better", high, [low], RULE) == v.SUPPORTED
    assert v.verdict("better", low, [high], RULE) == v.CONTRADICTED
    close = list(np.linspace(2000, 2100, 10))
    assert v.verdict("better", close, [[x + 10 for x in close]], RULE) == v.EQUIVALENT
    assert v.verdict("not_better", high, [low], RULE) == v.CONTRADICTED
    assert v.verdict("not_better", low, [high], RULE) == v.SUPPORTED
    assert v.verdict("best", high, [low, low], RULE) == v.SUPPORTED
    assert v.verdict("best", low, [low, high], RULE) == v.CONTRADICTED
    assert v.verdict("best", close, [low, [x + 10 for x in close]], RULE) == v.EQUIVALENT
    assert v.verdict("best", high, [low, list(np.linspace(3000, 5500, 5))], RULE) == v.OPEN


def test_best_within_the_margin_asks_no_tie_of_a_row_below() -> None:
    # 600 below X, neither beaten nor equivalent (TOST) at 10 seeds, but surely not better than X by the margin
    x = np.linspace(0, 3000, 10)
    below = x - 600
    assert not v.beats(x, below, RULE) and not v.equivalent(x, below, RULE)
    assert v.verdict("best", x, [below], RULE) == v.EQUIVALENT
    assert v.verdict("best", x, [below, x + 100], RULE) == v.OPEN  # a row 100 above: not shown within the margin


def test_holm() -> None:
    assert v.holm([0.01, 0.04, 0.03], 0.05) == [True, False, False]  # 0.01 <= 0.05/3, then 0.03 > 0.05/2
    assert v.holm([0.01, 0.02, 0.04], 0.05) == [True, True, True]


def test_seeds_needed_from_power() -> None:
    # sd 1,000 in both rows, 1,000 apart (beyond half the margin: a difference test): 2·(z.9875 + z.8)² · π/3
    a, b = np.array([-1.0, 1.0] * 5) * 1000 * np.sqrt(9 / 10) + 1000, np.array([-1.0, 1.0] * 5) * 1000 * np.sqrt(0.9)
    z = stats.norm.ppf(1 - 0.0125) + stats.norm.ppf(0.8)
    assert v.seeds_needed(a, b, RULE) == int(np.ceil(2 * z**2 * np.pi / 3))
    # a best claim's row against one as good: the test that it is not better by the margin (1,000 = one sd)
    assert v.seeds_needed(b, b, RULE, best=True) == int(np.ceil(2 * z**2 * np.pi / 3))


def planned_rule() -> v.Rule:
    from sb3_cheetah.report import read_plan
    from study.verdicts.run import PLAN

    return read_plan(PLAN).rule


def test_the_plans_later_looks_test_at_their_own_level() -> None:
    # amendment 3 of the verdicts: looks 1-4 at alpha / 4 as first written, looks 5-8 at 0.002
    rule = planned_rule()
    assert (rule.looks, rule.all_looks) == (4, 8)
    assert [rule.at(k).level for k in range(1, 9)] == [0.0125] * 4 + [0.002] * 4
    # a p-value of 0.005 decides at look 4, not at look 5
    a, b = np.arange(9.0), np.arange(9.0) - 3.5
    p = v.p_greater(a, b)
    assert 0.002 < p <= 0.0125 and v.beats(a, b, rule.at(4)) and not v.beats(a, b, rule.at(5))


@pytest.mark.slow
def test_each_verdict_types_false_positive_rate_is_at_most_alpha() -> None:
    # over the plan's eight looks (5 to 40 seeds a row); a plan that stops at 20 is never wrong more often
    rule = planned_rule()
    rates = v.false_positive_rates(rule, reps=1000)
    assert set(rates) == {(kind, wrong) for kind, wrong, *_ in v.NULLS}
    for key, rate in rates.items():
        assert rate <= 0.05, key
    # The simulation can fail: without the correction over looks, "A beats B" fires too often under a null.
    uncorrected = v.false_positive_rates(v.Rule(alpha=0.05, looks=1, margin=1000.0), looks=[5, 10, 15, 20], reps=400)
    assert uncorrected[("better", v.SUPPORTED)] > 0.05


@pytest.mark.slow
def test_each_verdict_types_false_positive_rate_is_at_most_alpha_with_two_cpu_kinds_as_blocks() -> None:
    # Amendment 2 of the verdicts: chunks of seeds from two kinds in turn, the second moving every row alike
    rates = v.false_positive_rates(planned_rule(), reps=1000, two_blocks=True)
    for key, rate in rates.items():
        assert rate <= 0.05, key


def test_a_claims_row_runs_as_the_planned_row_of_its_setting() -> None:
    import yaml

    from sb3_cheetah.experiments import load_tables
    from study.verdicts.run import PLAN, planned_row

    base, tables = load_tables()
    planned = yaml.safe_load(PLAN.read_text())["rows"]
    assert planned_row(["gamma", "0.9"], base, tables, planned) == ("gamma", "0.9")
    # Table 8's "θ 1, σ 0.1, 100k" is Table 3's 100,000 row; the paper's best configuration runs in its own table
    assert planned_row(["ou", "theta 1.0, sigma 0.1, 100k"], base, tables, planned) == ("total_steps", "100000")
    assert planned_row(["buffer_size", "10000"], base, tables, planned) == ("best", "best")
    with pytest.raises(ValueError, match="no planned row"):
        planned_row(["gamma", "0.99"], base, tables, {"gamma": ["0.9"]})


def test_each_kind_runs_its_own_block_and_a_kind_without_one_is_refused_with_one_line(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from sb3_cheetah import machine
    from study.verdicts.run import block_seed

    here, there = machine.kind_text(), "Other CPU (family/model 1/2, AVX2)"
    assert block_seed({"first_seed": 100, "blocks": {there: 100, here: 300}}, dry=False) == 300
    assert block_seed({"first_seed": 100, "blocks": {there: 100}}, dry=True) == 100  # --plan only shows the cost
    with pytest.raises(SystemExit) as stop:
        block_seed({"first_seed": 100, "blocks": {there: 100}}, dry=False)
    assert stop.value.code == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith(f"error: cpu={here!r} is invalid: the plan has blocks for {there!r}")


def test_undecided_claims_get_the_chunk_each_comparison_needs_next_on_this_kinds_block() -> None:
    import yaml

    from sb3_cheetah.report import Run
    from study.verdicts.run import PLAN, next_chunks

    plan = yaml.safe_load(PLAN.read_text())
    kind = next(iter(plan["blocks"]))
    first = plan["blocks"][kind]
    # nothing run: every planned row needs its first chunk of the block
    groups = next_chunks(plan, {}, kind, first)
    assert {(t, r) for t, seeds, rows in groups for r in rows} == {
        (t, r) for t, rows in plan["rows"].items() for r in rows
    }
    assert {seeds for _, seeds, _ in groups} == {plan["batch"]}

    # the best configuration has its first chunk here, γ 0.9 its first two: their comparison has its first look's
    # chunk, so neither runs more for it (the best configuration keeps its first chunk for the other comparisons),
    # and every other row needs its first chunk only
    def runs(n: int) -> list[Run]:
        return [Run(first + i, 3000.0 + i, kind, "abc1234", "2026-01-01") for i in range(n)]

    groups = next_chunks(plan, {("best", "best"): runs(5), ("gamma", "0.9"): runs(10)}, kind, first)
    found = {(t, r): seeds for t, seeds, rows in groups for r in rows}
    assert found[("best", "best")] == plan["batch"] and ("gamma", "0.9") not in found
    assert found[("gamma", "0.3")] == found[("optimizer", "SGD")] == plan["batch"]
    # Adam (the best configuration) against RMSProp, one chunk each here and undecided at look 1: both the next
    spread = [1000.0, 2500.0, 3002.0, 4000.0, 5500.0]  # around the best configuration's, neither apart nor close
    runs_rms = [Run(first + i, v, kind, "abc1234", "2026-01-01") for i, v in enumerate(spread)]
    groups = next_chunks(plan, {("best", "best"): runs(5), ("optimizer", "RMSProp"): runs_rms}, kind, first)
    found = {(t, r): seeds for t, seeds, rows in groups for r in rows}
    assert found[("best", "best")] == found[("optimizer", "RMSProp")] == 2 * plan["batch"]
    assert [seeds for _, seeds, _ in groups][-1] == 2 * plan["batch"] and groups[0][1] == plan["batch"]  # look 2 last
    # the same look 1 on another kind's block, the best configuration two chunks ahead here: RMSProp needs the
    # first chunk here only (the one both rows then share), not the best configuration's second
    other = next(k for k in plan["blocks"] if k != kind)
    there = plan["blocks"][other]
    best = [Run(there + i, 3000.0 + i, other, "abc1234", "2026-01-01") for i in range(5)] + runs(10)
    rms = [Run(there + i, v, other, "abc1234", "2026-01-01") for i, v in enumerate(spread)]
    groups = next_chunks(plan, {("best", "best"): best, ("optimizer", "RMSProp"): rms}, kind, first)
    found = {(t, r): seeds for t, seeds, rows in groups for r in rows}
    assert found[("optimizer", "RMSProp")] == plan["batch"] and found[("best", "best")] <= 2 * plan["batch"]


def test_only_the_claims_of_amendment_3_get_seeds_after_the_fourth_look() -> None:
    import yaml

    from sb3_cheetah.report import Run
    from study.verdicts.run import PLAN, next_chunks

    plan = yaml.safe_load(PLAN.read_text())
    kind = next(iter(plan["blocks"]))
    first = plan["blocks"][kind]
    assert "Adam beats RMSProp" in plan["later"]["claims"]
    assert "OU θ 1, σ 0.1 beats the best Gaussian noise" not in plan["later"]["claims"]

    def runs(values: list[float]) -> list[Run]:
        return [Run(first + i, x, kind, "abc1234", "2026-01-01") for i, x in enumerate(values)]

    # four chunks of each row, far too spread to decide: Adam (the best configuration) against RMSProp goes on to
    # a fifth chunk, the best configuration against Gaussian noise (a claim not named) does not
    best = runs([3000.0 + i for i in range(20)])
    wide = runs([[-3000.0, 0.0, 3002.0, 6000.0, 9000.0][i % 5] + i for i in range(20)])
    ran = {("best", "best"): best, ("optimizer", "RMSProp"): wide, ("gaussian", "mu 0, sigma 0.05"): wide}
    found = {(t, r): seeds for t, seeds, rows in next_chunks(plan, ran, kind, first) for r in rows}
    assert found[("optimizer", "RMSProp")] == found[("best", "best")] == 5 * plan["batch"]
    assert found.get(("gaussian", "mu 0, sigma 0.05"), 0) <= 4 * plan["batch"]
