"""The results' statistics: IQM, bootstrap intervals, verdicts, sample efficiency, --seeds.

Every interval is checked against a computation by hand (numpy only, no rliable), so a wrong
percentile, swapped bounds or a verdict read from the wrong side fails here.
"""
import math

from logo_agent.experiments import report, stats
from logo_agent.experiments.plan import load_preset, parse_seeds, PipelineError, with_seeds
import numpy as np
import pytest


def _iqm_by_hand(x):
    """Return the 25%-trimmed mean: drop floor(n / 4) values at each end, average the rest."""
    x = np.sort(np.asarray(x, dtype=float).reshape(-1))
    cut = len(x) // 4
    return float(np.mean(x[cut:len(x) - cut]))


def _bootstrap_by_hand(x, reps, seed, y=None):
    """Percentile 95% interval of IQM(x) (or IQM(x) - IQM(y)), seeds drawn as rliable draws.

    rliable's stratified bootstrap draws each resample's run indices with numpy's global
    ``np.random.choice(n, (n, tasks))``; with two inputs, x's then y's.
    """
    x = np.asarray(x, dtype=float)
    np.random.seed(seed)
    values = []
    for _ in range(reps):
        v = _iqm_by_hand(x[np.random.choice(len(x), (len(x), 1))])
        if y is not None:
            y = np.asarray(y, dtype=float)
            v -= _iqm_by_hand(y[np.random.choice(len(y), (len(y), 1))])
        values.append(v)
    low, high = np.percentile(values, [2.5, 97.5])
    return float(low), float(high)


def test_the_iqm_is_the_mean_of_the_middle_half():
    assert stats.iqm([1, 2, 3, 4, 5, 6, 7, 8]) == pytest.approx(4.5)   # mean of 3..6
    assert stats.iqm([0, 10, 20, 30, 1000]) == pytest.approx(20.0)      # one cut at each end
    assert stats.iqm([0.2, 0.9, 1.0]) == pytest.approx(0.7)             # n < 4: plain mean
    rng = np.random.default_rng(1)
    x = rng.random(13)
    assert stats.iqm(x) == pytest.approx(_iqm_by_hand(x))


def test_the_bootstrap_interval_is_the_hand_computed_percentile_interval():
    x = [0.70, 0.80, 0.85, 0.95, 1.0, 1.0]
    est, low, high = stats.interval(x, reps=300, seed=4)
    assert est == pytest.approx(_iqm_by_hand(x))
    assert (low, high) == pytest.approx(_bootstrap_by_hand(x, 300, 4))
    assert low < est < high
    # The same data and seed give the same interval, and the caller's random state is kept.
    np.random.seed(11)
    expected = np.random.random()
    np.random.seed(11)
    assert stats.interval(x, reps=300, seed=4) == (est, low, high)
    assert np.random.random() == expected


def test_the_difference_interval_resamples_each_method_on_its_own():
    x, y = [4e4, 6e4, 8e4, 1e5, 1.2e5], [2e5, 2e5, 1.6e5, 2e5, 1.4e5]
    est, low, high = stats.difference_interval(y, x, reps=300, seed=2)
    assert est == pytest.approx(_iqm_by_hand(y) - _iqm_by_hand(x))
    assert (low, high) == pytest.approx(_bootstrap_by_hand(y, 300, 2, y=x))


def test_the_probability_of_improvement_counts_pairs_with_ties_half():
    # Pairs (x > y): 1 beats 0; 2 beats 0 and ties both 2s; 3 beats all: (1 + 2 + 3) / 9.
    p, low, high = stats.probability_of_improvement([1, 2, 3], [0, 2, 2], reps=200)
    assert p == pytest.approx(6 / 9)
    assert 0.0 <= low <= p <= high <= 1.0


def test_the_binomial_interval_is_clopper_pearson():
    rate, low, high = stats.binomial_interval(0, 20)
    assert rate == 0.0 and low == 0.0
    assert high == pytest.approx(1 - 0.025 ** (1 / 20))   # closed form with no successes
    rate, low, high = stats.binomial_interval(20, 20)
    assert low == pytest.approx(0.025 ** (1 / 20)) and high == 1.0


@pytest.mark.parametrize('ci, threshold, direction, expected', [
    ([0.96, 1.0], 0.95, '>=', 'met'),
    ([0.95, 1.0], 0.95, '>=', 'met'),            # on the threshold is on its side
    ([0.90, 0.97], 0.95, '>=', 'inconclusive'),
    ([0.80, 0.94], 0.95, '>=', 'missed'),
    ([0.00, 0.04], 0.05, '<=', 'met'),
    ([0.02, 0.12], 0.05, '<=', 'inconclusive'),
    ([0.06, 0.20], 0.05, '<=', 'missed'),
    ([2048, 40960], 0.0, '>', 'met'),             # the difference excludes 0
    ([0.0, 40960], 0.0, '>', 'inconclusive'),
    ([0.0, 0.0], 0.0, '>', 'missed'),             # both censored: no difference
    ([-4096, -1024], 0.0, '>', 'missed'),
    ([0.51, 0.80], 0.5, '>', 'met'),
])
def test_a_verdict_comes_from_where_the_interval_lies(ci, threshold, direction, expected):
    assert stats.verdict(ci, threshold, direction) == expected


def test_an_interval_with_swapped_bounds_is_refused():
    with pytest.raises(ValueError, match='low <= high'):
        stats.verdict([1.0, 0.9], 0.95, '>=')


def test_fewer_than_five_seeds_decide_nothing():
    four = stats.seeds_target('waypoint', 'x', [1.0, 1.0, 1.0, 1.0], 0.95, '>=', 'logo')
    assert four.ci == (1.0, 1.0) and four.verdict() == 'inconclusive'
    assert four.to_json()['why'] == 'fewer than 5 seeds'
    five = stats.seeds_target('waypoint', 'x', [1.0] * 5, 0.95, '>=', 'logo')
    assert five.verdict() == 'met'
    none = stats.seeds_target('waypoint', 'x', [], 0.95, '>=', 'logo_demos').to_json()
    assert none['verdict'] == 'inconclusive' and none['why'] == 'not run by this preset'


def _rows(rates, batch=2048):
    return [{'env_steps': batch * (i + 1), 'train_success_rate': r}
            for i, r in enumerate(rates)]


def test_sample_efficiency_is_the_first_step_at_90_percent_and_the_area_under_the_curve():
    eff = stats.sample_efficiency(_rows([0.0, 0.5, math.nan, 0.9, 0.8, 1.0]))
    assert eff.steps_to_threshold == 4 * 2048 and not eff.censored
    # NaN (no episode ended) counts as 0; each rate held over its batch's 2048 steps.
    assert eff.auc == pytest.approx((0.5 + 0.9 + 0.8 + 1.0) / 6)
    never = stats.sample_efficiency(_rows([0.1, 0.85, 0.6]))
    assert never.censored and never.steps_to_threshold == 3 * 2048 == never.budget
    assert stats.sample_efficiency(_rows([1.0] * 4)).auc == pytest.approx(1.0)


def _per_seed(success, steps=None, auc=None, sampled=None, collisions=None):
    out = {}
    for i, s in enumerate(success):
        out[str(i)] = {'success_rate': s, 'sampled_success_rate': (sampled or success)[i],
                       'collision_rate': (collisions or [0.0] * len(success))[i]}
        if steps is not None:
            out[str(i)].update(steps_to_90=steps[i], auc=auc[i],
                               steps_to_90_censored=steps[i] >= 40960)
    return {'per_seed': out, 'seeds': list(range(len(success)))}


def test_the_targets_and_their_table_carry_the_intervals(monkeypatch):
    monkeypatch.setattr(stats, 'REPS', 200)
    preset = load_preset('quick')
    tasks = {
        'waypoint': {
            'logo': _per_seed([1.0, 0.95, 1.0, 1.0, 1.0], [6144, 8192, 6144, 10240, 8192],
                              [0.8, 0.82, 0.85, 0.8, 0.79]),
            'trpo': _per_seed([1.0, 0.0, 0.65, 1.0, 0.3], [40960, 40960, 30720, 40960,
                                                           40960], [0.1, 0.2, 0.3, 0.1, 0.2]),
        },
        'obstacle': {'behavior': {'collision_rate': 0.55, 'episodes': 20},
                     'logo': _per_seed([0.8, 0.75, 0.85], collisions=[0.1, 0.2, 0.05])},
    }
    targets = stats.targets_json(report.build_targets(preset, tasks))
    by_name = {t['name']: t for t in targets}
    for t in targets:
        assert {'task', 'name', 'verdict', 'estimate', 'ci'} <= set(t)
    steps = by_name['LOGO (pi_b) reaches 90% training success in fewer env steps than TRPO '
                    '(sparse)']
    assert steps['verdict'] == 'met' and steps['ci'][0] > 0
    assert steps['estimate'] == pytest.approx(40960 - _iqm_by_hand([6144, 8192, 6144, 10240,
                                                                    8192]))
    assert steps['probability_of_improvement']['estimate'] == pytest.approx(1.0)
    assert by_name['LOGO (pi_b) success >= 95%, argmax actions']['verdict'] == 'met'
    assert by_name['LOGO from the bags success >= 95%, argmax actions']['verdict'] == \
        'inconclusive'
    # Three obstacle seeds: an interval, but no verdict.
    obstacle = by_name['LOGO (pi_b) success >= 90%, argmax actions']
    assert obstacle['ci'] is not None and obstacle['verdict'] == 'inconclusive'
    # One policy over 20 episodes: 11 collisions do not show "most episodes".
    behavior = by_name['the behavior policy collides in most episodes (> 50%), argmax actions']
    assert behavior['verdict'] == 'inconclusive' and behavior['ci'][0] < 0.5 < behavior['ci'][1]
    lines = '\n'.join(report._target_lines(targets))
    assert '| LOGO (pi_b) success >= 95%, argmax actions | 100% [' in lines
    assert 'P(improvement) 1.00 [1.00, 1.00]' in lines
    assert '*inconclusive* (fewer than 5 seeds)' in lines


@pytest.mark.parametrize('text, seeds', [
    ('100-104', (100, 101, 102, 103, 104)),
    ('0,1,5-9', (0, 1, 5, 6, 7, 8, 9)),
    ('7', (7,)),
    (' 3 , 4-5 ', (3, 4, 5)),
])
def test_seeds_are_parsed_from_lists_and_ranges(text, seeds):
    assert parse_seeds(text) == seeds


@pytest.mark.parametrize('text, message', [
    ('', 'bad item'), ('1,,2', 'bad item'), ('a', 'bad item'), ('-3', 'bad item'),
    ('1.5', 'bad item'), ('5-3', 'runs backwards'), ('1,0-2', 'seed 1 given twice'),
])
def test_bad_seeds_are_one_line_errors(text, message):
    with pytest.raises(PipelineError, match=message) as exc:
        parse_seeds(text)
    assert '\n' not in str(exc.value)


def test_a_preset_runs_on_other_seeds_with_its_methods_seed_counts():
    preset = with_seeds(load_preset('quick'), parse_seeds('100-104'))
    for task in preset.tasks:
        assert task.seeds == (100, 101, 102, 103, 104)
        for method, own in task.method_seeds.items():
            assert own == task.seeds[:len(own)]
    keys = {(t.name, m, s) for t in preset.tasks for m, s in t.runs()}
    assert all(s >= 100 for _, _, s in keys)


def test_logo_pipeline_refuses_bad_seeds_in_one_line_before_running_anything(capsys, tmp_path):
    from logo_agent import cli
    out = tmp_path / 'out'
    assert cli.main(['pipeline', '--preset', 'quick', '--seeds', '9-5', '--out', str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and "--seeds '9-5': range '9-5' runs backwards" in err
    assert not out.exists()
