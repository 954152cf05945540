"""The verdict on a claim about settings, from the final returns of two or more rows over seeds.

Every comparison of rows A and B is a one-sided Mann–Whitney U test (:func:`p_greater`): distribution-free, and its
statistic over n·m is the probability of improvement P(A > B) that rliable reports. Where the runs come from
several blocks (CPU kinds, each with seeds of its own), it is the stratified test of van Elteren (1960): the sum of
the blocks' U statistics, whose exact null distribution is the convolution of theirs, so a block that shifts or
spreads both rows cannot make a false positive. A sequential plan looks at the data ``looks`` times, and every test
at every look is made at ``alpha / looks`` (Bonferroni over looks), so each verdict type's false-positive rate over
all looks is at most ``alpha``. A plan may go on for ``later_looks`` more, each test at the smaller
``later_level`` (the verdicts' amendment 3); each verdict type's rate over all the looks is then checked by
simulation (:func:`false_positive_rates`, in the tests, with one block and with two), Bonferroni's bound being
``alpha + later_looks · later_level``.

- A beats B (``better``): *supported* when A beats B at that level, *contradicted* when B beats A, *equivalent*
  when two one-sided tests put A − B within ±``margin`` (TOST on shifted samples).
- A does not beat B (``not_better``): *contradicted* when A beats B; *supported* when B + margin beats A (A is not
  better by a margin or more).
- X is best (``best``): *contradicted* when some other row beats X (Holm's correction over the other rows);
  *supported* when X beats every other row (an intersection–union test: each at the level, no correction);
  *equivalent* (X is best or tied within the margin) when every other row O is beaten by X or shown not better
  than X by the margin (X + margin beats O: a one-sided test, as ``not_better``'s), and not all are beaten.

Anything else is *not decided* at this number of seeds; :func:`seeds_needed` says how many a row it would take.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from scipy import stats

SUPPORTED, CONTRADICTED, EQUIVALENT, OPEN = "supported", "contradicted", "equivalent", "not decided"
KINDS = ("best", "better", "not_better")
Values = Sequence[float] | np.ndarray  # final returns of one row, one per seed
Row = Values | Sequence[Values]  # a row's returns: one sequence, or one per block (the same blocks in every row)


@dataclass(frozen=True)
class Rule:
    """The rule's numbers, fixed before a round (``study/verdicts/plan.yml``)."""

    alpha: float = 0.05  # each verdict type's false-positive rate over all looks
    looks: int = 4  # looks at the data (5, 10, 15, 20 seeds)
    margin: float = 1000.0  # equivalence margin, in return
    # A best claim's equivalence: each row not beaten is shown not better by the margin (one-sided); False: as
    # first written, within ±margin by two one-sided tests (the verdicts' amendment 1, study/verdicts/README.md)
    one_sided_best: bool = True
    # Looks after the first ``looks`` (amendment 3: 25 to 40 seeds), each test at each of them at ``later_level``
    later_looks: int = 0
    later_level: float = 0.0
    look: int = 1  # the look whose tests this rule makes: 1 .. all_looks

    @property
    def all_looks(self) -> int:
        return self.looks + self.later_looks

    @property
    def level(self) -> float:
        """The level of every test at this look."""
        return self.alpha / self.looks if self.look <= self.looks else self.later_level

    def at(self, look: int) -> Rule:
        """The rule of one look."""
        return replace(self, look=look)


@functools.cache
def _u_pmf(n: int, m: int) -> np.ndarray:
    """P(U = u), u = 0 .. n·m, of the Mann–Whitney statistic of n against m draws of one continuous distribution:
    the counts of the n + m orderings by U (the Gaussian binomial coefficient's recursion) over their number."""
    counts = np.zeros((n + 1, m + 1, n * m + 1))
    counts[0, :, 0] = counts[:, 0, 0] = 1
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            # the largest value is one of the first sample (it beats all j others) or of the second
            counts[i, j, j:] = counts[i - 1, j, : n * m + 1 - j]
            counts[i, j] += counts[i, j - 1]
    return counts[n, m] / math.comb(n + m, n)


def blocks(row: Row) -> list[np.ndarray]:
    """A row's returns per block: a flat sequence of numbers is a single block."""
    if len(row) and np.ndim(row[0]) == 0:
        return [np.asarray(row, dtype=float)]
    return [np.asarray(b, dtype=float) for b in row]


def pooled(row: Row) -> np.ndarray:
    """A row's returns over all its blocks."""
    found = blocks(row)
    return np.concatenate(found) if found else np.zeros(0)


def p_greater(a: Row, b: Row, shift: float = 0.0) -> float:
    """One-sided p-value of the Mann–Whitney U test that ``a + shift`` is stochastically greater than ``b``,
    stratified by block where the rows have several (the sum of the blocks' U; blocks where a row has no run add
    nothing): exact (as ``scipy.stats.mannwhitneyu(method="exact")`` for one block) without ties, the normal
    approximation with ties (scipy's, with its tie and continuity corrections, summed over the blocks)."""
    pairs = [(x + shift, y) for x, y in zip(blocks(a), blocks(b), strict=True) if len(x) and len(y)]
    if not pairs:
        return 1.0
    if any(len(np.unique(np.concatenate([x, y]))) < len(x) + len(y) for x, y in pairs):
        if len(pairs) == 1:
            x, y = pairs[0]
            return float(stats.mannwhitneyu(x, y, alternative="greater", method="asymptotic").pvalue)
        u = mean = var = 0.0
        for x, y in pairs:
            n, m = len(x), len(y)
            _, counts = np.unique(np.concatenate([x, y]), return_counts=True)
            u += float((x[:, None] > y[None, :]).sum() + 0.5 * (x[:, None] == y[None, :]).sum())
            mean += n * m / 2
            var += n * m / 12 * ((n + m + 1) - float((counts**3 - counts).sum()) / ((n + m) * (n + m - 1)))
        return float(stats.norm.sf((u - mean - 0.5) / math.sqrt(var))) if var > 0 else 1.0
    pmf = np.ones(1)
    u = 0
    for x, y in pairs:
        pmf = np.convolve(pmf, _u_pmf(len(x), len(y)))
        u += int((x[:, None] > y[None, :]).sum())
    return float(min(1.0, pmf[u:].sum()))


def beats(a: Row, b: Row, rule: Rule) -> bool:
    return p_greater(a, b) <= rule.level


def equivalent(a: Row, b: Row, rule: Rule) -> bool:
    """Two one-sided tests: A − B > −margin and A − B < margin, each at the rule's level."""
    return max(p_greater(a, b, rule.margin), p_greater(b, a, rule.margin)) <= rule.level


def holm(p_values: Sequence[float], level: float) -> list[bool]:
    """Which hypotheses Holm's step-down procedure rejects at family-wise ``level``, in the given order."""
    order = sorted(range(len(p_values)), key=lambda i: p_values[i])
    rejected = [False] * len(p_values)
    for rank, i in enumerate(order):
        if p_values[i] > level / (len(p_values) - rank):
            break
        rejected[i] = True
    return rejected


def verdict(kind: str, first: Row, others: Sequence[Row], rule: Rule) -> str:
    """The verdict on a claim: ``kind`` is ``better`` or ``not_better`` (``others`` holds the second row) or
    ``best`` (``others`` holds every other row of the table)."""
    return verdict_of_pairs(kind, [(first, o) for o in others], rule)


def verdict_of_pairs(kind: str, pairs: Sequence[tuple[Row, Row]], rule: Rule) -> str:
    """:func:`verdict` where each comparison brings its own runs of the claim's row (a best claim's row X against
    each other row O on the blocks and seeds that the two share): ``pairs`` holds (X, O) for each O."""
    if kind == "best":
        beaten_by = holm([p_greater(o, x) for x, o in pairs], rule.level)
        if any(beaten_by):
            return CONTRADICTED
        wins = [beats(x, o, rule) for x, o in pairs]
        if all(wins):
            return SUPPORTED

        def not_better(x: Row, o: Row) -> bool:
            return p_greater(x, o, rule.margin) <= rule.level if rule.one_sided_best else equivalent(x, o, rule)

        return EQUIVALENT if all(w or not_better(x, o) for (x, o), w in zip(pairs, wins, strict=True)) else OPEN
    ((first, second),) = pairs
    if kind == "better":
        if beats(first, second, rule):
            return SUPPORTED
        if beats(second, first, rule):
            return CONTRADICTED
        return EQUIVALENT if equivalent(first, second, rule) else OPEN
    if kind == "not_better":
        if beats(first, second, rule):
            return CONTRADICTED
        return SUPPORTED if p_greater(second, first, rule.margin) <= rule.level else OPEN
    raise ValueError(f"kind={kind!r} is invalid: one of {', '.join(KINDS)}")


def seeds_needed(a: Row, b: Row, rule: Rule, power: float = 0.8, best: bool = False) -> int | None:
    """Seeds a row for the comparison of A and B to be decided with ``power``, from the observed means and pooled
    spread, at the first looks' level (the later looks' where it takes more seeds than the first looks have): a
    difference test when the rows differ by more than half the margin, else the equivalence test; for
    a ``best`` claim's A against another row B, the one-sided test that B is not better by the margin (normal
    approximation; Mann–Whitney's efficiency, 3/π of the t test's, included; a row's blocks pooled). None: never
    (the observed difference is the margin itself)."""
    a, b = pooled(a), pooled(b)
    diff = abs(float(np.mean(a)) - float(np.mean(b)))
    sd = math.sqrt((float(np.var(a, ddof=1)) + float(np.var(b, ddof=1))) / 2)
    if best:
        gap = rule.margin + float(np.mean(a)) - float(np.mean(b))
    else:
        gap = diff if diff > rule.margin / 2 else rule.margin - diff
    if gap <= 0:
        return None

    def seeds(level: float) -> int:
        z = stats.norm.ppf(1 - level) + stats.norm.ppf(power)
        return math.ceil(2 * (z * sd / gap) ** 2 * math.pi / 3)

    found = seeds(rule.at(1).level)
    # beyond the first looks' seeds, the later looks' smaller level decides
    return seeds(rule.later_level) if rule.later_looks and found > rule.looks * CHUNK else found


def sequential(
    kind: str,
    first: np.ndarray,
    others: list[np.ndarray],
    rule: Rule,
    looks: Sequence[int],
    block: np.ndarray | None = None,
) -> str:
    """The verdict of a sequential plan: looked at after each number of seeds in ``looks`` (look k at the rule's
    level of look k), stopped once decided; ``block`` gives each seed's block (a test stratified by it), none: one
    block."""
    found = OPEN
    for look, n in enumerate(looks, 1):
        if block is None:
            found = verdict(kind, first[:n], [o[:n] for o in others], rule.at(look))
        else:
            ids = np.unique(block[:n])
            split = [[row[:n][block[:n] == b] for b in ids] for row in (first, *others)]
            found = verdict(kind, split[0], split[1:], rule.at(look))
        if found != OPEN:
            break
    return found


def draw(rng: np.random.Generator, shape: tuple[int, ...], collapsing: bool) -> np.ndarray:
    """Final returns under a null: normal with the best configuration's spread (sd 1,000), or a run that collapses
    one time in five (a second mode 2,000 lower), the shape HalfCheetah's returns often have."""
    values = rng.normal(2000.0, 1000.0, size=shape)
    if collapsing:
        values = np.where(
            rng.random(shape) < 0.2, rng.normal(200.0, 300.0, size=shape), rng.normal(2500.0, 600.0, size=shape)
        )
    return values


NULLS = (
    # (claim kind, verdict, shift of the first row, shifts of the others): the least favourable truth for each
    # verdict type, where it is false but as close to true as it gets.
    ("better", SUPPORTED, 0.0, (0.0,)),
    ("better", CONTRADICTED, 0.0, (0.0,)),
    ("better", EQUIVALENT, 1.0, (0.0,)),  # × margin: the difference is the margin itself
    ("not_better", CONTRADICTED, 0.0, (0.0,)),
    ("not_better", SUPPORTED, 1.0, (0.0,)),
    ("best", SUPPORTED, 0.0, (0.0, -10.0, -10.0, -10.0, -10.0, -10.0)),  # tied with one row, far above the rest
    ("best", CONTRADICTED, 0.0, (0.0,) * 6),
    ("best", EQUIVALENT, 0.0, (1.0, -10.0, -10.0, -10.0, -10.0, -10.0)),  # one row better by the margin
)
# Two blocks: seeds in chunks of 5, the chunks of the blocks in turn; the second block's returns shifted by two
# margins and spread 1.5 times as much (a CPU kind that moves every setting alike)
SECOND_BLOCK_SHIFT, SECOND_BLOCK_SPREAD, CHUNK = 2.0, 1.5, 5


def false_positive_rates(
    rule: Rule, looks: Sequence[int] | None = None, reps: int = 2000, seed: int = 0, two_blocks: bool = False
) -> dict[tuple[str, str], float]:
    """Each verdict type's simulated rate under its least favourable null (:data:`NULLS`), the larger over the two
    distributions of :func:`draw`: how often the plan gives that verdict when it is false. ``looks``: the seeds a
    row at each look (default: a chunk of :data:`CHUNK` more at each of the rule's looks, 5 to 40 with amendment
    3's). ``two_blocks``: the seeds come from two blocks in turn, the second moved as :data:`SECOND_BLOCK_SHIFT`
    and ``_SPREAD`` say, and every test is stratified by block."""
    looks = looks or [CHUNK * k for k in range(1, rule.all_looks + 1)]
    block = (np.arange(max(looks)) // CHUNK) % 2 if two_blocks else None
    rates: dict[tuple[str, str], float] = {}
    for kind, wrong, first_shift, shifts in NULLS:
        worst = 0.0
        for collapsing in (False, True):
            rng = np.random.default_rng(seed)
            hits = 0
            for _ in range(reps):
                rows = draw(rng, (1 + len(shifts), max(looks)), collapsing)
                if block is not None:
                    moved = 2000.0 + SECOND_BLOCK_SPREAD * (rows - 2000.0) + SECOND_BLOCK_SHIFT * rule.margin
                    rows = np.where(block == 1, moved, rows)
                first = rows[0] + first_shift * rule.margin
                others = [row + s * rule.margin for row, s in zip(rows[1:], shifts, strict=True)]
                hits += sequential(kind, first, others, rule, looks, block) == wrong
            worst = max(worst, hits / reps)
        rates[(kind, wrong)] = worst
    return rates
