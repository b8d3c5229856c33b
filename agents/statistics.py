"""Statistics of results: exact bounds of rates, bootstrap intervals of means (plain, stratified by
run, and of paired differences), rliable's probability of improvement. Pure numpy; every interval
is seeded, so tables rebuild exactly.

Choices (docs/results.md): percentile bootstrap, 2000 resamples, 95 %. Over several runs the
bootstrap is hierarchical: runs are resampled, then episodes within each drawn run, so the interval
carries the spread between runs as well as within them (rliable's stratified bootstrap over runs,
applied to the mean; its interquartile mean needs more runs than a row has, 5-10).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np


def binomial_upper(k: int, n: int, confidence: float = 0.95) -> float:
    """Exact (Clopper-Pearson) one-sided upper bound of a rate seen ``k`` times in ``n`` trials:
    the largest ``p`` with ``P(X <= k | n, p) >= 1 - confidence``. ``k = 0``: ``1 - (1 - c)^(1/n)``."""
    if n <= 0:
        return 1.0
    if k >= n:
        return 1.0
    alpha = 1.0 - confidence
    if k == 0:
        return 1.0 - alpha ** (1.0 / n)
    lo, hi = k / n, 1.0
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if _binom_cdf(k, n, mid) >= alpha:
            lo = mid
        else:
            hi = mid
    return lo


def _binom_cdf(k: int, n: int, p: float) -> float:
    logs = [math.lgamma(n + 1) - math.lgamma(i + 1) - math.lgamma(n - i + 1) for i in range(k + 1)]
    return float(sum(math.exp(c + i * math.log(p) + (n - i) * math.log1p(-p)) for i, c in enumerate(logs)))


def mean_interval(
    values: np.ndarray, confidence: float = 0.95, resamples: int = 2000, seed: int = 0
) -> tuple[float, float, float]:
    """Mean and a percentile-bootstrap interval of it (``resamples`` draws, seeded)."""
    if values.size == 0:
        return (math.nan, math.nan, math.nan)
    rng = np.random.default_rng(seed)
    means = rng.choice(values, (resamples, values.size)).mean(axis=1)
    lo, hi = np.quantile(means, [(1 - confidence) / 2, 1 - (1 - confidence) / 2])
    return float(values.mean()), float(lo), float(hi)


def hierarchical_interval(
    per_run: Sequence[np.ndarray], confidence: float = 0.95, resamples: int = 2000, seed: int = 0
) -> tuple[float, float, float]:
    """Mean over runs of each run's mean, and a bootstrap interval resampling runs and then, within
    each drawn run, its episodes. One run: the plain bootstrap over its episodes."""
    runs = [np.asarray(r, dtype=float) for r in per_run if len(r)]
    if not runs:
        return (math.nan, math.nan, math.nan)
    if len(runs) == 1:
        return mean_interval(runs[0], confidence, resamples, seed)
    rng = np.random.default_rng(seed)
    means = np.empty(resamples)
    for b in range(resamples):
        drawn = rng.integers(len(runs), size=len(runs))
        means[b] = np.mean([rng.choice(runs[i], runs[i].size).mean() for i in drawn])
    lo, hi = np.quantile(means, [(1 - confidence) / 2, 1 - (1 - confidence) / 2])
    return float(np.mean([r.mean() for r in runs])), float(lo), float(hi)


def run_prediction_interval(
    per_run: Sequence[np.ndarray], n_episodes: int, confidence: float = 0.95
) -> tuple[float, float]:
    """Where the mean of one *new* run over ``n_episodes`` new episodes falls: the bracket a user
    who trains a new seed and evaluates it should land in. A random-effects prediction interval:
    run means spread normally around the method's mean as the runs seen do (their sample
    variance ``s2``, over ``n`` runs), and the new evaluation adds its own episode noise (the
    runs' mean within-run variance ``w`` over ``n_episodes``): the mean of the runs' means
    ``+- t(n - 1) * sqrt(s2 * (1 + 1/n) + w / n_episodes)``, clipped to the range of the episodes
    seen (a mean cannot leave it). Fewer than 2 runs: no spread between runs to go on, ``nan``.

    Not a bootstrap over the runs seen: a new run falls outside the range of ``n`` others with
    probability ``2 / (n + 1)``, so resampling 9 runs covers a tenth at most ~80 % (measured:
    ``scripts/study/new_run_check.py``, docs/results.md)."""
    runs = [np.asarray(r, dtype=float) for r in per_run if len(r)]
    if len(runs) < 2 or n_episodes < 1:
        return (math.nan, math.nan)
    means = np.array([r.mean() for r in runs])
    within = float(np.mean([r.var(ddof=1) if r.size > 1 else 0.0 for r in runs]))
    n = len(runs)
    half = student_t_quantile(0.5 + confidence / 2, n - 1) * math.sqrt(
        float(means.var(ddof=1)) * (1 + 1 / n) + within / n_episodes
    )
    low, high = min(float(r.min()) for r in runs), max(float(r.max()) for r in runs)
    return (max(float(means.mean()) - half, low), min(float(means.mean()) + half, high))


def student_t_quantile(p: float, df: int) -> float:
    """The ``p`` quantile (``p`` > 0.5) of Student's t with ``df`` (whole) degrees of freedom, by
    bisection on its exact CDF (Abramowitz & Stegun 26.7.3-4); pure Python, like the rest here."""
    if df < 1 or not 0.5 < p < 1:
        raise ValueError(f"student_t_quantile needs df >= 1 and 0.5 < p < 1, got df={df}, p={p}")
    lo, hi = 0.0, 1.0
    while _t_cdf(hi, df) < p:
        hi *= 2
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _t_cdf(mid, df) < p else (lo, mid)
    return 0.5 * (lo + hi)


def _t_cdf(t: float, df: int) -> float:
    """P(T <= t) for t >= 0 from A(t|df) = P(|T| <= t), a finite sum for whole ``df``."""
    theta = math.atan(t / math.sqrt(df))
    c2, sin = math.cos(theta) ** 2, math.sin(theta)
    if df % 2:
        term, total = math.cos(theta), 0.0
        for k in range(1, (df - 1) // 2 + 1):  # cos + 2/3 cos^3 + (2*4)/(3*5) cos^5 + ...
            total += term
            term *= c2 * (2 * k) / (2 * k + 1)
        a = 2 / math.pi * (theta + sin * total)
    else:
        term, total = 1.0, 0.0
        for k in range(1, df // 2 + 1):  # 1 + 1/2 cos^2 + (1*3)/(2*4) cos^4 + ...
            total += term
            term *= c2 * (2 * k - 1) / (2 * k)
        a = sin * total
    return 0.5 + a / 2


def paired_difference(
    a: Mapping[int, float], b: Mapping[int, float], confidence: float = 0.95, resamples: int = 2000, seed: int = 0
) -> tuple[int, float, float, float]:
    """``a - b`` over the episodes (seeds) both have: (pairs, mean difference, interval)."""
    common = sorted(set(a) & set(b))
    if not common:
        return (0, math.nan, math.nan, math.nan)
    d = np.array([a[s] - b[s] for s in common], dtype=float)
    return (len(common), *mean_interval(d, confidence, resamples, seed))


def _paired_stack(a_runs: Sequence[np.ndarray], b_runs: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Both sides' runs as (runs, episodes) arrays; they must share their episodes."""
    a, b = (np.stack([np.asarray(r, dtype=float) for r in side]) for side in (a_runs, b_runs))
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"paired runs need the same episodes: {a.shape[1]} against {b.shape[1]}")
    return a, b


def paired_runs_difference(
    a_runs: Sequence[np.ndarray],
    b_runs: Sequence[np.ndarray],
    confidence: float = 0.95,
    resamples: int = 2000,
    seed: int = 0,
) -> tuple[float, float, float]:
    """Mean over ``a_runs`` minus mean over ``b_runs``, every run an array over the *same* episodes in
    the same order, with a bootstrap interval that resamples each side's runs and, once for both
    sides, the episodes: the spread between runs stays in, the episodes' difficulty cancels."""
    a, b = _paired_stack(a_runs, b_runs)
    rng = np.random.default_rng(seed)
    episodes = rng.integers(a.shape[1], size=(resamples, a.shape[1]))

    def drawn_means(runs: np.ndarray) -> np.ndarray:
        # per resample: the drawn runs' mean at every episode (a weighted sum of runs), then the
        # mean over the drawn episodes, shared by both sides
        weights = np.stack(
            [np.bincount(d, minlength=len(runs)) for d in rng.integers(len(runs), size=(resamples, len(runs)))]
        )
        per_episode = (weights / len(runs)) @ runs
        return np.take_along_axis(per_episode, episodes, axis=1).mean(axis=1)

    diffs = drawn_means(a) - drawn_means(b)
    lo, hi = np.quantile(diffs, [(1 - confidence) / 2, 1 - (1 - confidence) / 2])
    return float(a.mean() - b.mean()), float(lo), float(hi)


def probability_of_improvement(
    a_runs: Sequence[np.ndarray],
    b_runs: Sequence[np.ndarray],
    confidence: float = 0.95,
    resamples: int = 2000,
    seed: int = 0,
) -> tuple[float, float, float]:
    """rliable's probability of improvement P(X > Y): the chance that a run of ``a`` scores higher
    than a run of ``b`` (a run's score: its mean over the episodes; a tie counts one half), over
    every pair of runs, with a bootstrap interval that resamples each side's runs and, once for
    both, the episodes (every run an array over the *same* episodes, as in
    :func:`paired_runs_difference`)."""
    a, b = _paired_stack(a_runs, b_runs)

    def improvement(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        # x: (..., runs of a), y: (..., runs of b) -> the share of pairs where a's run is higher
        gt = x[..., :, None] > y[..., None, :]
        eq = x[..., :, None] == y[..., None, :]
        return (gt + 0.5 * eq).mean(axis=(-2, -1))

    rng = np.random.default_rng(seed)
    n = a.shape[1]
    counts = np.stack([np.bincount(d, minlength=n) for d in rng.integers(n, size=(resamples, n))]) / n
    scores_a, scores_b = counts @ a.T, counts @ b.T  # (resamples, runs): each run on the drawn episodes
    drawn_a = np.take_along_axis(scores_a, rng.integers(len(a), size=(resamples, len(a))), axis=1)
    drawn_b = np.take_along_axis(scores_b, rng.integers(len(b), size=(resamples, len(b))), axis=1)
    lo, hi = np.quantile(improvement(drawn_a, drawn_b), [(1 - confidence) / 2, 1 - (1 - confidence) / 2])
    return float(improvement(a.mean(axis=1), b.mean(axis=1))), float(lo), float(hi)


def percent(rate: float) -> str:
    """A rate as a percentage, two significant digits (no exponent): 0.0075 -> "0.75 %", 1.0 -> "100 %"."""
    pct = 100 * rate
    return f"{pct:.0f} %" if pct >= 10 else f"{pct:.2g} %"
