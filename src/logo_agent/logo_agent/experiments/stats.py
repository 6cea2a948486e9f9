"""Statistics of the pipeline's results: interval estimates over seeds and target verdicts.

Pure: numpy, scipy and rliable (Agarwal et al. 2021, "Deep RL at the edge of the statistical
precipice"), no torch, no rclpy. One value per seed (a run's evaluation success rate, its
steps to 90% training success...) is the unit of every estimate here:

* the **interquartile mean** (IQM: the mean of the middle 50% of the values, rliable's
  ``aggregate_iqm``, i.e. ``scipy.stats.trim_mean(x, 0.25)``),
* its **stratified bootstrap** 95% confidence interval (rliable's ``get_interval_estimates``,
  percentile method): seeds resampled with replacement, ``REPS`` times,
* the interval of a **difference** of two methods' IQMs (each method's seeds resampled on
  their own: rliable's ``StratifiedIndependentBootstrap``),
* the **probability of improvement** P(X > Y) (rliable: the Mann-Whitney U statistic over
  the pairs of seeds, ties counting half) and its interval,
* a **binomial** interval (Clopper-Pearson) for one policy evaluated over N episodes (the
  behavior policy: one policy, no seeds to resample).

rliable's bootstraps draw from numpy's global random state; :func:`_seeded` seeds it for the
call and puts the caller's state back, so an interval is a function of its data and ``seed``.

A **verdict** compares a target's interval with its threshold: ``met`` when the whole
interval lies on the target's side, ``missed`` when the whole interval lies on the other
side, ``inconclusive`` otherwise, and always ``inconclusive`` with fewer than ``MIN_SEEDS``
seeds per method: n seeds give C(2n-1, n) distinct resamples (3 seeds: 10, 5 seeds: 126), and
the 2.5% and 97.5% percentiles of 10 values are no interval (3 seeds at 100% give [1, 1]).
"""
import contextlib
import dataclasses
import logging
import math
from typing import Any, Callable, Dict, Iterator, List, Optional, Sequence, Tuple

import numpy as np

#: Bootstrap resamples per interval (rliable's default is 50000, its performance profiles'
#: 2000). rliable resamples in Python: 2000 take about 0.5 s per interval (the probability of
#: improvement, a Mann-Whitney U per resample, about 2 s).
REPS = 2000
CONFIDENCE = 0.95
#: Fewer seeds than this never decide a target (see the module docstring).
MIN_SEEDS = 5
MET, MISSED, INCONCLUSIVE = 'met', 'missed', 'inconclusive'
#: A target's side of its threshold: ``>=`` / ``<=`` include the threshold, ``>`` / ``<``
#: do not (the interval of "LOGO needs fewer steps" must exclude a difference of 0).
DIRECTIONS = ('>=', '>', '<=', '<')


@contextlib.contextmanager
def _seeded(seed: int) -> Iterator[None]:
    """Seed numpy's global random state (rliable's bootstraps draw from it), then restore it."""
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(state)


def _column(values: Sequence[float], what: str = 'values') -> np.ndarray:
    """Return ``values`` as rliable's (runs x tasks) matrix: one task, one row per seed."""
    x = np.asarray(values, dtype=float).reshape(-1)
    if x.size == 0:
        raise ValueError(f'{what}: no values')
    if not np.isfinite(x).all():
        raise ValueError(f'{what}: not finite: {x.tolist()}')
    return x.reshape(-1, 1)


def iqm(values: Sequence[float]) -> float:
    """Return the interquartile mean of ``values`` (rliable's ``aggregate_iqm``)."""
    from rliable import metrics  # lazy: rliable imports scipy, arch, pandas (about 2 s)
    return float(metrics.aggregate_iqm(_column(values)))


def _statistic(name: str) -> Callable[[np.ndarray], float]:
    from rliable import metrics  # lazy: see iqm()
    if name == 'iqm':
        return metrics.aggregate_iqm
    if name == 'mean':
        return metrics.aggregate_mean
    raise ValueError(f"statistic: expected 'iqm' or 'mean', got {name!r}")


def _interval(scores: Any, func: Callable[..., Any], reps: Optional[int], seed: int
              ) -> Tuple[float, float, float]:
    from rliable import library  # lazy: see iqm()
    # rliable logs one INFO line per interval through absl: not news for a report's log.
    logging.getLogger('absl').setLevel(logging.WARNING)
    with _seeded(seed):
        point, interval = library.get_interval_estimates(
            {'x': scores}, lambda *a: np.array([func(*a)]), reps=reps or REPS,
            confidence_interval_size=CONFIDENCE)
    low, high = np.asarray(interval['x'], dtype=float).reshape(2)
    return float(np.asarray(point['x']).reshape(-1)[0]), float(low), float(high)


def interval(values: Sequence[float], statistic: str = 'iqm', reps: Optional[int] = None,
             seed: int = 0) -> Tuple[float, float, float]:
    """Return (estimate, low, high): ``statistic`` of the seeds' values and its 95% interval.

    Stratified bootstrap over the seeds, percentile method (rliable).
    """
    func = _statistic(statistic)
    return _interval(_column(values), func, reps, seed)


def difference_interval(x: Sequence[float], y: Sequence[float], statistic: str = 'iqm',
                        reps: Optional[int] = None, seed: int = 0) -> Tuple[float, float, float]:
    """Return (estimate, low, high) of ``statistic(x) - statistic(y)``, each resampled alone."""
    func = _statistic(statistic)
    return _interval([_column(x, 'x'), _column(y, 'y')], lambda a, b: func(a) - func(b),
                     reps, seed)


def probability_of_improvement(x: Sequence[float], y: Sequence[float], reps: Optional[int] = None,
                               seed: int = 0) -> Tuple[float, float, float]:
    """Return (estimate, low, high) of P(a seed of X scores higher than a seed of Y)."""
    from rliable import metrics  # lazy: see iqm()
    return _interval([_column(x, 'x'), _column(y, 'y')], metrics.probability_of_improvement,
                     reps, seed)


def binomial_interval(successes: int, trials: int) -> Tuple[float, float, float]:
    """Return (rate, low, high): the exact (Clopper-Pearson) 95% interval of a rate."""
    from scipy import stats  # lazy: with rliable's other dependencies
    if trials < 1 or not 0 <= successes <= trials:
        raise ValueError(f'binomial_interval: need 0 <= successes <= trials, trials >= 1; got '
                         f'{successes} of {trials}')
    ci = stats.binomtest(int(successes), int(trials)).proportion_ci(CONFIDENCE, 'exact')
    return successes / trials, float(ci.low), float(ci.high)


def verdict(ci: Optional[Sequence[float]], threshold: float, direction: str) -> str:
    """Return met / missed / inconclusive: where the interval ``ci`` = [low, high] lies.

    ``direction`` is the target's side of ``threshold`` (``>=``, ``>``, ``<=``, ``<``): met
    when the whole interval is on it, missed when the whole interval is on the other side,
    inconclusive when it straddles the threshold (or there is no interval).
    """
    if direction not in DIRECTIONS:
        raise ValueError(f'direction: expected one of {DIRECTIONS}, got {direction!r}')
    if ci is None:
        return INCONCLUSIVE
    low, high = (float(v) for v in ci)
    if not (math.isfinite(low) and math.isfinite(high)) or low > high:
        raise ValueError(f'ci: expected [low, high] with low <= high, got {list(ci)}')
    if direction == '>=':
        met, missed = low >= threshold, high < threshold
    elif direction == '>':
        met, missed = low > threshold, high <= threshold
    elif direction == '<=':
        met, missed = high <= threshold, low > threshold
    else:
        met, missed = high < threshold, low >= threshold
    return MET if met else MISSED if missed else INCONCLUSIVE


# ---------------------------------------------------------------------------- sample efficiency


@dataclasses.dataclass(frozen=True)
class Efficiency:
    """One run's sample efficiency, from its metrics.csv rows."""

    steps_to_threshold: float    # env steps when the success rate first reached the threshold
    censored: bool               # never reached: steps_to_threshold is the budget
    auc: float                   # area under the success curve over the budget, in [0, 1]
    budget: float                # env steps of the run


def sample_efficiency(rows: Sequence[Dict[str, float]], threshold: float = 0.9,
                      key: str = 'train_success_rate',
                      budget: Optional[float] = None) -> Efficiency:
    """Return a run's steps to ``threshold`` success (censored at the budget) and its AUC.

    ``rows``: metrics.csv rows (``env_steps`` cumulative after each iteration, ``key`` the
    success rate of the episodes that ended in that iteration's batch). The run reaches the
    threshold at the ``env_steps`` of the first row whose rate is >= ``threshold``; a run that
    never does is censored at ``budget`` (default: its last row's env steps). The area under
    the curve is the success rate integrated over env steps (each iteration's rate held over
    the steps its batch took), divided by the budget: 1 is success in every episode from the
    first batch on. A batch where no episode ended (NaN) counts as 0: none reached the goal.
    """
    if not rows:
        raise ValueError('sample_efficiency: no metrics rows')
    steps = np.array([float(r['env_steps']) for r in rows])
    rate = np.array([float(r.get(key, math.nan)) for r in rows])
    rate = np.where(np.isfinite(rate), rate, 0.0)
    budget = float(steps[-1] if budget is None else budget)
    widths = np.diff(np.concatenate([[0.0], steps]))
    inside = steps <= budget
    auc = float(np.sum(rate[inside] * widths[inside]) / budget)
    hit = np.flatnonzero((rate >= threshold) & inside)
    if hit.size:
        return Efficiency(float(steps[hit[0]]), False, auc, budget)
    return Efficiency(budget, True, auc, budget)


# ---------------------------------------------------------------------------- targets


@dataclasses.dataclass(frozen=True)
class Target:
    """One claim: ``name`` holds when the estimate's interval lies ``direction`` ``threshold``."""

    task: str
    name: str
    threshold: float
    direction: str
    kind: str                    # 'seeds', 'difference' or 'binomial'
    estimate: Optional[float] = None
    ci: Optional[Tuple[float, float]] = None
    n_seeds: Optional[Dict[str, int]] = None
    extra: Dict[str, Any] = dataclasses.field(default_factory=dict)

    def verdict(self) -> str:
        if self.kind != 'binomial' and (not self.n_seeds
                                        or min(self.n_seeds.values()) < MIN_SEEDS):
            return INCONCLUSIVE
        return verdict(self.ci, self.threshold, self.direction)

    def to_json(self) -> Dict[str, Any]:
        out = {'task': self.task, 'name': self.name, 'verdict': self.verdict(),
               'estimate': self.estimate, 'ci': list(self.ci) if self.ci else None,
               'threshold': self.threshold, 'direction': self.direction, 'kind': self.kind,
               'statistic': {'seeds': 'IQM over seeds, stratified bootstrap',
                             'difference': 'difference of IQMs over seeds, bootstrap',
                             'binomial': 'rate over episodes, Clopper-Pearson'}[self.kind],
               'n_seeds': self.n_seeds, **self.extra}
        fewest = min((self.n_seeds or {}).values(), default=0)
        if self.kind == 'binomial' and self.ci is None:
            out['why'] = 'not evaluated'
        elif self.kind != 'binomial' and fewest == 0:
            out['why'] = 'not run by this preset'
        elif self.kind != 'binomial' and fewest < MIN_SEEDS:
            out['why'] = f'fewer than {MIN_SEEDS} seeds'
        return out


def seeds_target(task: str, name: str, values: Sequence[float], threshold: float,
                 direction: str, method: str, seed: int = 0, **extra: Any) -> Target:
    """Return a target on one method's per-seed values (IQM and its interval)."""
    values = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    if len(values) < 2:  # no interval from one seed
        return Target(task, name, threshold, direction, 'seeds',
                      values[0] if values else None, n_seeds={method: len(values)},
                      extra=extra)
    est, low, high = interval(values, seed=seed)
    return Target(task, name, threshold, direction, 'seeds', est, (low, high),
                  {method: len(values)}, extra)


def difference_target(task: str, name: str, x: Sequence[float], y: Sequence[float],
                      methods: Tuple[str, str], direction: str = '>', threshold: float = 0.0,
                      seed: int = 0, **extra: Any) -> Target:
    """Return a target on IQM(x) - IQM(y) (methods[0] is x), with P(x > y) and its interval."""
    n = {methods[0]: len(x), methods[1]: len(y)}
    if min(n.values()) < 2:  # no interval from one seed
        return Target(task, name, threshold, direction, 'difference', n_seeds=n, extra=extra)
    est, low, high = difference_interval(x, y, seed=seed)
    p, p_low, p_high = probability_of_improvement(x, y, seed=seed)
    return Target(task, name, threshold, direction, 'difference', est, (low, high), n,
                  dict(extra, probability_of_improvement={'estimate': p,
                                                          'ci': [p_low, p_high]}))


def binomial_target(task: str, name: str, rate: Optional[float], episodes: int,
                    threshold: float, direction: str, **extra: Any) -> Target:
    """Return a target on one policy's rate over ``episodes`` evaluation episodes."""
    if rate is None or not episodes:
        return Target(task, name, threshold, direction, 'binomial', extra=extra)
    est, low, high = binomial_interval(int(round(rate * episodes)), int(episodes))
    return Target(task, name, threshold, direction, 'binomial', est, (low, high),
                  extra=dict(extra, episodes=int(episodes)))


def summarize_values(values: Sequence[float], seed: int = 0) -> Dict[str, Any]:
    """Return {'iqm', 'ci', 'n'} of per-seed values (None where there are none)."""
    values = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    if not values:
        return {'iqm': None, 'ci': None, 'n': 0}
    if len(values) == 1:  # one seed: no interval
        return {'iqm': values[0], 'ci': None, 'n': 1}
    est, low, high = interval(values, seed=seed)
    return {'iqm': est, 'ci': [low, high], 'n': len(values)}


def targets_json(targets: List[Target]) -> List[Dict[str, Any]]:
    """Return the targets as summary.json's ``targets`` list."""
    return [t.to_json() for t in targets]
