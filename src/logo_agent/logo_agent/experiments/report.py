"""REPORT.md, summary.json and the plots of ``logo pipeline`` (logo_agent.experiments.pipeline)."""
import logging
import math
import os
from pathlib import Path
import platform
from typing import Any, Dict, List, Optional, Sequence, Tuple

from logo_agent.core.config import load_config
from logo_agent.core.demos import (
    DemonstrationError, load_demonstration_set, TERMINAL_OTHER, TERMINAL_SUCCESS,
)
from logo_agent.core.fileio import read_json, write_json, write_text
from logo_agent.core.paths import PACKAGE_DIR
from logo_agent.core.plots import pyplot, save_figure
from logo_agent.experiments import stats
from logo_agent.experiments.plan import (
    config_root, EVAL_METRICS, LABELS, needs_bags, trajectory_waypoints,
)
from logo_agent.training.rundir import read_metrics
import numpy as np


LOG = logging.getLogger('logo.report')

#: Sample efficiency: env steps until the training episodes' success rate first reaches this.
EFFICIENCY_THRESHOLD = 0.9
#: The per-seed values each method's intervals are computed from (summary ``intervals``).
INTERVALS = ('success_rate', 'collision_rate', 'sampled_success_rate',
             'sampled_collision_rate', 'steps_to_90', 'auc')
TARGETS = {
    'waypoint': 'LOGO (pi_b) success >= 95% with argmax and with sampled actions, and it '
                'reaches 90% training success in fewer env steps than TRPO (sparse); LOGO '
                'from the bags >= 95% (argmax)',
    'obstacle': 'LOGO (pi_b) success >= 90% with collisions <= 5% (argmax); the behavior '
                'policy collides in most episodes; LOGO from the bags >= 90% with '
                'collisions <= 5% (argmax)',
}


def _nan(x: Any) -> Optional[float]:
    return None if x is None or (isinstance(x, float) and math.isnan(x)) else float(x)


def _aggregate(rows: List[Dict[str, Any]]) -> Dict[str, Any]:
    def stat(key):
        vals = [r[key] for r in rows if _nan(r.get(key)) is not None]
        return (float(np.mean(vals)) if vals else None,
                float(np.std(vals)) if len(vals) > 1 else None)
    out = {}
    for key in EVAL_METRICS:
        out[key], out[key + '_std'] = stat(key)
    return out


def _sampled(rows: List[Dict[str, Any]]) -> Optional[Dict[str, Any]]:
    """Aggregate of the sampled-action evaluations (None for caches without them)."""
    rows = [r['sampled'] for r in rows if r.get('sampled')]
    return _aggregate(rows) if rows else None


def display_path(path: str, out_dir: Path) -> str:
    """``path`` as a reader finds it: in the package (``logo_agent/...``) or relative to OUT.

    The summary is committed and read on other machines, so it holds no absolute paths of the
    checkout that produced it.
    """
    p = Path(path).resolve()
    try:
        return str(Path(PACKAGE_DIR.name) / p.relative_to(PACKAGE_DIR))
    except ValueError:
        return os.path.relpath(p, Path(out_dir).resolve())


def summarize(preset, runs, evals, behavior, out_dir: Path = Path('.')) -> Dict[str, Any]:
    """Per task and method: mean (and std over seeds) of the evaluation metrics.

    The top-level metrics use argmax actions; ``sampled`` holds the same aggregate with
    actions drawn from the policy.
    """
    tasks: Dict[str, Any] = {}
    for task in preset.tasks:
        methods: Dict[str, Any] = {}
        b = evals.get((task.name, 'behavior', None))
        if b:
            methods['behavior'] = dict(_aggregate([b]), seeds=[], env_steps=None,
                                       episodes=b['episodes'], sampled=_sampled([b]),
                                       policy=display_path(behavior['npz'][task.name],
                                                           out_dir))
        for method in task.methods:
            keys = [k for k in runs if k[0] == task.name and k[1] == method]
            rows = [evals[k] for k in keys if k in evals]
            steps, efficiency = [], {}
            for k in keys:
                metrics = read_metrics(str(runs[k]))
                if metrics:
                    steps.append(int(metrics[-1]['env_steps']))
                    efficiency[k] = stats.sample_efficiency(metrics, EFFICIENCY_THRESHOLD)
            per_seed = {str(k[2]): _per_seed(evals.get(k), efficiency.get(k))
                        for k in keys if k in evals or k in efficiency}
            methods[method] = dict(_aggregate(rows), sampled=_sampled(rows),
                                   seeds=sorted(k[2] for k in keys),
                                   env_steps=max(steps) if steps else None,
                                   iterations=task.iterations_of(method),
                                   per_seed=per_seed,
                                   intervals=_intervals(per_seed),
                                   episodes=preset.eval_episodes)
        tasks[task.name] = methods
    return tasks


def _per_seed(ev: Optional[Dict[str, Any]], eff: Optional[stats.Efficiency]
              ) -> Dict[str, Any]:
    """One seed's evaluation (argmax and sampled) and sample efficiency, for summary.json."""
    out: Dict[str, Any] = {m: _nan(ev[m]) if ev else None for m in EVAL_METRICS}
    smp = (ev or {}).get('sampled') or {}
    out.update({f'sampled_{m}': _nan(smp.get(m)) for m in ('success_rate', 'collision_rate')})
    if eff is not None:
        out.update(steps_to_90=eff.steps_to_threshold, steps_to_90_censored=eff.censored,
                   auc=eff.auc, budget=eff.budget)
    return out


def _intervals(per_seed: Dict[str, Dict[str, Any]]) -> Dict[str, Any]:
    """IQM over seeds and its 95% stratified-bootstrap interval of each ``INTERVALS`` value."""
    out = {key: stats.summarize_values([s.get(key) for s in per_seed.values()])
           for key in INTERVALS}
    out['steps_to_90']['censored'] = sum(1 for s in per_seed.values()
                                         if s.get('steps_to_90_censored'))
    return out


def _values(methods: Dict[str, Any], method: str, key: str) -> List[float]:
    """Per-seed ``key`` of ``method`` (none when the preset does not run it)."""
    per_seed = (methods.get(method) or {}).get('per_seed') or {}
    return [v[key] for v in per_seed.values() if _nan(v.get(key)) is not None]


def build_targets(preset, tasks: Dict[str, Any]) -> List[stats.Target]:
    """Return every target of the preset's tasks, each with its estimate and interval.

    Success and collision rates: the IQM over seeds of each seed's evaluation; "fewer steps"
    and "larger area": the interval of the difference of the two methods' IQMs (TRPO's steps
    are censored at the budget where it never reached 90%: a lower bound, so the difference
    errs against LOGO). The behavior policy is one policy: its rate over the evaluation
    episodes, with a binomial interval.
    """
    out: List[stats.Target] = []
    for task in preset.tasks:
        methods = tasks.get(task.name, {})
        t = task.name

        def rate(name, method, key, threshold, direction):
            out.append(stats.seeds_target(t, name, _values(methods, method, key), threshold,
                                          direction, method, metric=key))

        if t == 'waypoint':
            rate('LOGO (pi_b) success >= 95%, argmax actions', 'logo', 'success_rate',
                 0.95, '>=')
            rate('LOGO (pi_b) success >= 95%, sampled actions', 'logo',
                 'sampled_success_rate', 0.95, '>=')
            out.append(stats.difference_target(
                t, 'LOGO (pi_b) reaches 90% training success in fewer env steps than TRPO '
                '(sparse)', _values(methods, 'trpo', 'steps_to_90'),
                _values(methods, 'logo', 'steps_to_90'), ('trpo', 'logo'), '>', 0.0,
                metric='steps_to_90', difference='TRPO (sparse) - LOGO (pi_b), env steps'))
            out.append(stats.difference_target(
                t, 'LOGO (pi_b) has a larger area under the success curve than TRPO (sparse)',
                _values(methods, 'logo', 'auc'), _values(methods, 'trpo', 'auc'),
                ('logo', 'trpo'), '>', 0.0, metric='auc',
                difference='LOGO (pi_b) - TRPO (sparse), area under the curve'))
            rate('LOGO from the bags success >= 95%, argmax actions', 'logo_demos',
                 'success_rate', 0.95, '>=')
        elif t == 'obstacle':
            rate('LOGO (pi_b) success >= 90%, argmax actions', 'logo', 'success_rate',
                 0.9, '>=')
            rate('LOGO (pi_b) collisions <= 5%, argmax actions', 'logo', 'collision_rate',
                 0.05, '<=')
            beh = methods.get('behavior') or {}
            out.append(stats.binomial_target(
                t, 'the behavior policy collides in most episodes (> 50%), argmax actions',
                _nan(beh.get('collision_rate')), int(beh.get('episodes') or 0), 0.5, '>',
                method='behavior', metric='collision_rate'))
            rate('LOGO from the bags success >= 90%, argmax actions', 'logo_demos',
                 'success_rate', 0.9, '>=')
            rate('LOGO from the bags collisions <= 5%, argmax actions', 'logo_demos',
                 'collision_rate', 0.05, '<=')
    return out


def _pct(x: Optional[float], std: Optional[float] = None) -> str:
    if x is None:
        return '-'
    return f'{100 * x:.0f}%' + (f' ± {100 * std:.0f}' if std is not None else '')


def _num(x: Optional[float], std: Optional[float] = None, fmt: str = '{:.2f}') -> str:
    if x is None:
        return '-'
    return fmt.format(x) + (f' ± {fmt.format(std)}' if std is not None else '')


#: What the learning curves show per task: metrics.csv columns, with their axis titles.
CURVES = {
    'waypoint': (('train_success_rate', 'success rate'),),
    'obstacle': (('train_success_rate', 'success rate'),
                 ('train_collision_rate', 'collision rate')),
}


def _band(curves: List[List[Dict[str, float]]], key: str):
    """Return steps and the mean, min, max over seeds of ``key`` (NaN where no seed has one)."""
    n = min(len(c) for c in curves)
    steps = np.array([r['env_steps'] for r in curves[0][:n]], dtype=float)
    y = np.array([[r.get(key, math.nan) for r in c[:n]] for c in curves], dtype=float)
    ok = np.isfinite(y)
    count = ok.sum(axis=0)
    have = count > 0
    mean = np.full(n, math.nan)
    mean[have] = np.where(ok, y, 0.0).sum(axis=0)[have] / count[have]
    low = np.where(have, np.min(np.where(ok, y, np.inf), axis=0), math.nan)
    high = np.where(have, np.max(np.where(ok, y, -np.inf), axis=0), math.nan)
    return steps, mean, low, high


def learning_curves_figure(task: str, curves: Dict[str, List[List[Dict[str, float]]]],
                           reference: Optional[Dict[str, Any]] = None) -> Any:
    """Return the figure of ``task``'s learning curves: success (and collision) rate vs steps.

    ``curves[method]`` holds one list of metrics.csv rows per seed; each method is drawn as
    its mean over seeds with a min..max band, from the training episodes of each iteration
    (``train_success_rate``, ``train_collision_rate``: actions sampled from the policy).
    ``reference`` (the behavior policy's evaluation: ``success_rate``, ``collision_rate``,
    ``actions``) is a horizontal dashed line on each axis. The y axes are fixed to 0..1, the
    legend sits below the axes.
    """
    plt = pyplot()
    panels = CURVES[task]
    fig, axes = plt.subplots(1, len(panels), figsize=(5.0 * len(panels), 3.8), squeeze=False)
    handles, labels = [], []
    for ax, (key, title) in zip(axes[0], panels):
        for method, runs in curves.items():
            runs = [c for c in runs if c]
            if not runs:
                continue
            steps, mean, low, high = _band(runs, key)
            if not np.isfinite(mean).any():
                continue
            ok = np.isfinite(mean)
            line, = ax.plot(steps[ok], mean[ok], lw=1.5)
            if len(runs) > 1:
                ax.fill_between(steps[ok], low[ok], high[ok], color=line.get_color(),
                                alpha=0.2, lw=0)
            label = f'{LABELS[method]} ({len(runs)} seed{"s" if len(runs) > 1 else ""})'
            if label not in labels:
                handles.append(line)
                labels.append(label)
        ref_key = key.replace('train_', '')
        if reference and _nan(reference.get(ref_key)) is not None:
            line = ax.axhline(reference[ref_key], color='k', ls='--', lw=1.0)
            label = f"behavior policy, evaluated ({reference.get('actions', 'argmax')} actions)"
            if label not in labels:
                handles.append(line)
                labels.append(label)
        ax.set_ylim(0.0, 1.0)
        ax.set_xlabel('environment steps')
        ax.set_ylabel(f'{title} (training episodes, sampled actions)', fontsize=8)
        ax.set_title(f'{task}: {title}')
        ax.grid(alpha=0.3)
    fig.suptitle('mean over seeds, band = min..max', fontsize=9)
    fig.tight_layout()
    if handles:
        fig.legend(handles, labels, loc='upper center', bbox_to_anchor=(0.5, 0.0),
                   ncol=min(3, len(handles)), fontsize=8, frameon=False)
    return fig


def _behavior_reference(methods: Dict[str, Any]) -> Optional[Dict[str, Any]]:
    """Return the behavior policy's evaluation the curves compare with (sampled if known)."""
    beh = methods.get('behavior')
    if not beh:
        return None
    if beh.get('sampled'):
        return dict(beh['sampled'], actions='sampled')
    return dict(beh, actions='argmax')


def _plot_curves(preset, runs, out_dir: Path, tasks: Optional[Dict[str, Any]] = None
                 ) -> Dict[str, str]:
    files = {}
    for task in preset.tasks:
        curves = {method: [read_metrics(str(run)) for k, run in sorted(runs.items())
                           if k[0] == task.name and k[1] == method]
                  for method in task.methods}
        if not any(any(c) for c in curves.values()):
            continue
        reference = _behavior_reference((tasks or {}).get(task.name, {}))
        fig = learning_curves_figure(task.name, curves, reference)
        name = f'learning_curves_{task.name}.png'
        save_figure(fig, out_dir / name, dpi=90)
        files[task.name] = name
    return files


def _frame_paths(ax, points: np.ndarray, margin: float = 0.15) -> None:
    """Equal aspect, limits tight around ``points`` (N x 2), legend below the axes."""
    low, high = points.min(axis=0) - margin, points.max(axis=0) + margin
    ax.set_xlim(low[0], high[0])
    ax.set_ylim(low[1], high[1])
    ax.set_aspect('equal')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc='upper center', bbox_to_anchor=(0.5, -0.12), ncol=2,
              frameon=False)


def _path_figsize(points: np.ndarray, height: float = 5.0) -> Tuple[float, float]:
    span = np.ptp(points, axis=0) + 0.3
    return (float(np.clip(height * span[0] / max(span[1], 1e-6), 3.5, 10.0)), height + 1.0)


def _plot_paths(preset, paths, deployment, out_dir: Path) -> Dict[str, str]:
    plt = pyplot()
    files = {}
    for task in preset.tasks:
        items = [(m, p) for (t, m), p in paths.items() if t == task.name]
        if not items:
            continue
        wps = np.asarray(trajectory_waypoints(preset, task), dtype=float)
        points = [wps, np.zeros((1, 2))]
        points += [np.asarray(p['path'], dtype=float)[:, :2] for _, p in items]
        if task.name == 'obstacle':
            points.append(np.array([[-0.1, 0.4], [0.1, 0.6]]))
        points = np.concatenate(points)
        fig, ax = plt.subplots(figsize=_path_figsize(points))
        for method, p in items:
            xy = np.asarray(p['path'])
            ax.plot(xy[:, 0], xy[:, 1], label=f"{LABELS[method]}: {p['reached']}/"
                    f"{len(p['waypoints'])} in {p['time']:.1f} s"
                    + (' (collided)' if p['collision'] else ''))
        ax.plot(wps[:, 0], wps[:, 1], 'k*', markersize=12, label='waypoints')
        ax.plot([0], [0], 'ko', label='start')
        if task.name == 'obstacle':
            ax.add_patch(plt.Circle((0.0, 0.5), 0.1, color='grey', alpha=0.6))
        ax.set_title(f'{task.name}: paths through the waypoints\n(PyBullet)', fontsize=10)
        _frame_paths(ax, points)
        fig.tight_layout()
        name = f'trajectories_{task.name}.png'
        save_figure(fig, out_dir / name, dpi=90)
        files[task.name] = name
    if deployment and deployment.get('path'):
        xy = np.asarray(deployment['path'], dtype=float)[:, :2]
        wps = np.asarray(deployment['waypoints'], dtype=float)
        points = np.concatenate([xy, wps])
        fig, ax = plt.subplots(figsize=_path_figsize(points))
        ax.plot(xy[:, 0], xy[:, 1], label='LOGO policy node, sim node realtime (from the bag)')
        ax.plot(wps[:, 0], wps[:, 1], 'k*', markersize=12, label='waypoints')
        ax.set_title('deployment over ROS 2', fontsize=10)
        _frame_paths(ax, points)
        fig.tight_layout()
        save_figure(fig, out_dir / 'deployment.png', dpi=90)
        files['deployment'] = 'deployment.png'
    return files


def _history(timing: Dict[str, Any]) -> List[str]:
    rows = ['| invocation finished (UTC) | runs trained | wall [min] | CPU [min] |',
            '|---|---:|---:|---:|']
    for h in timing.get('history', []):
        rows.append(f"| {h.get('finished')} | {h.get('runs_trained')}/{h.get('runs_total')} | "
                    f"{h['wall_seconds'] / 60:.1f} | {h['cpu_seconds'] / 60:.1f} |")
    return rows


def _fmt(value: Optional[float], metric: str) -> str:
    """Format one value of ``metric``: rates in %, env steps in thousands (k), AUC 0.00."""
    if value is None:
        return '-'
    if metric.endswith('rate'):
        return f'{100 * value:.0f}%'
    if metric.startswith('steps'):
        return f'{value / 1000:.1f}k' if abs(value) >= 1000 else f'{value:.0f}'
    return f'{value:.2f}'


def _fmt_ci(estimate: Optional[float], ci: Optional[Sequence[float]], metric: str) -> str:
    """``estimate [low, high]`` (``estimate`` alone without an interval)."""
    if estimate is None:
        return '-'
    if not ci:
        return _fmt(estimate, metric)
    if metric.endswith('rate'):
        return f'{100 * estimate:.0f}% [{100 * ci[0]:.0f}, {100 * ci[1]:.0f}]'
    return f'{_fmt(estimate, metric)} [{_fmt(ci[0], metric)}, {_fmt(ci[1], metric)}]'


def _interval_lines(task: str, methods: Dict[str, Any]) -> List[str]:
    """Return the table of each method's IQMs over seeds with their 95% intervals."""
    cols = [('success_rate', 'success'), ('sampled_success_rate', 'success, sampled')]
    if task == 'obstacle':
        cols += [('collision_rate', 'collisions'),
                 ('sampled_collision_rate', 'collisions, sampled')]
    cols += [('steps_to_90', 'env steps to 90% training success'),
             ('auc', 'area under the success curve')]
    lines = ['| method | seeds | ' + ' | '.join(title for _, title in cols) + ' |',
             '|---|---:|' + '---:|' * len(cols)]
    for method, m in methods.items():
        iv = m.get('intervals')
        if not iv:
            continue
        cells = []
        for key, _ in cols:
            cell = _fmt_ci(iv[key]['iqm'], iv[key]['ci'], key)
            if key == 'steps_to_90' and iv[key].get('censored'):
                cell += f" ({iv[key]['censored']} of {iv[key]['n']} never)"
            cells.append(cell)
        lines.append(f"| {LABELS[method]} | {len(m['seeds'])} | " + ' | '.join(cells) + ' |')
    return lines


def _target_lines(targets: List[Dict[str, Any]]) -> List[str]:
    """Return the targets table: estimate, 95% interval, seeds, verdict."""
    lines = ['| target | estimate [95% interval] | threshold | seeds | verdict |',
             '|---|---:|---:|---:|---|']
    for t in targets:
        metric = t.get('metric', '')
        if t['kind'] == 'difference':
            measured = _fmt_ci(t['estimate'], t['ci'], metric)
            poi = t.get('probability_of_improvement')
            measured = f"{t.get('difference')}: {measured}"
            if poi:
                measured += (f"; P(improvement) {poi['estimate']:.2f} "
                             f"[{poi['ci'][0]:.2f}, {poi['ci'][1]:.2f}]")
            threshold = f"{t['direction']} 0"
        else:
            measured = _fmt_ci(t['estimate'], t['ci'], metric)
            if t['kind'] == 'binomial':
                measured += f" (one policy, {t.get('episodes', '-')} episodes)"
            threshold = f"{t['direction']} {_fmt(t['threshold'], metric)}"
        seeds = ', '.join(f'{LABELS.get(k, k)} {v}' for k, v in (t['n_seeds'] or {}).items())
        verdict = {'met': 'met', 'missed': '**missed**'}.get(t['verdict'], '*inconclusive*')
        if t.get('why'):
            verdict += f" ({t['why']})"
        lines.append(f"| {t['name']} | {measured} | {threshold} | {seeds or '-'} | "
                     f'{verdict} |')
    return lines


def demonstration_summary(preset, bags: Dict[str, Path], out_dir: Path
                          ) -> Dict[str, Dict[str, Any]]:
    """Per task with bags: what was recorded, and what the demonstration methods read from it.

    Read back the way training reads it (``load_demonstration_set`` with the task's
    projection), so the counts are what each method's discriminator or BC saw.
    """
    out: Dict[str, Dict[str, Any]] = {}
    for task in preset.tasks:
        bag = bags.get(task.name)
        if bag is None:
            continue
        methods = [m for m in task.methods if needs_bags(task.name, m)]
        base = load_config(str(config_root() / task.base))
        projection = base.guidance.projection
        entry: Dict[str, Any] = {'bag': display_path(str(bag), out_dir),
                                 'methods': methods, 'projection': projection}
        recorded = read_json(Path(bag).with_suffix('.json')) or {}
        outcomes: Dict[str, int] = {}
        for r in recorded.get('results', []):
            outcomes[r.get('outcome', '?')] = outcomes.get(r.get('outcome', '?'), 0) + 1
        entry['recorded'] = {'episodes': recorded.get('episodes'), 'outcomes': outcomes}
        kept = base.guidance.demo_episodes
        entry['demo_episodes'] = kept
        try:
            demos = load_demonstration_set(str(bag), task=base.env.task,
                                           projection=projection, episodes=kept)
        except DemonstrationError as exc:
            entry['error'] = str(exc)
            out[task.name] = entry
            continue
        actions = np.asarray(demos.actions).reshape(-1).astype(int)
        counts = np.bincount(actions)
        top = [(int(i), int(counts[i])) for i in np.argsort(-counts)[:3] if counts[i]]
        terminals = demos.terminals if demos.terminals is not None else np.zeros(0)
        entry.update(samples=int(len(actions)), observation_columns=int(
            demos.observations.shape[1]), at_goal=int(np.sum(terminals == TERMINAL_SUCCESS)),
            other_ends=int(np.sum(terminals == TERMINAL_OTHER)), top_actions=top)
        out[task.name] = entry
    return out


def _demonstration_lines(demos: Dict[str, Dict[str, Any]]) -> List[str]:
    if not demos:
        return []
    lines = ['## Demonstrations', '',
             'Each task with demonstration methods records one bag (sim node, the behavior '
             'policy in the policy node, demo_recorder); every such method reads the same '
             'bag the same way. "at their goal": episodes whose last command was sent within '
             "the goal tolerance (plus one period's travel) of it, the absorbing state s_a+ "
             'of the discriminator; the rest ended otherwise (the bag does not tell a timeout '
             'from a collision) and count as ended without termination. "samples read" '
             'counts what training reads: with demo_episodes reached, the samples of the '
             'episodes at their goal only.', '',
             '| task | bag | recorded episodes (outcomes) | samples read | observation '
             'columns | episodes at their goal | most frequent actions (index: samples) | '
             'methods |', '|---|---|---|---:|---:|---:|---|---|']
    for task, d in demos.items():
        rec = d.get('recorded') or {}
        outcomes = ', '.join(f'{k} {v}' for k, v in sorted(rec.get('outcomes', {}).items()))
        if 'error' in d:
            lines.append(f"| {task} | `{d['bag']}` | {rec.get('episodes', '-')} ({outcomes}) "
                         f"| unreadable: {d['error']} | | | | |")
            continue
        top = ', '.join(f'{i}: {n}' for i, n in d['top_actions'])
        methods = ', '.join(LABELS.get(m, m) for m in d['methods'])
        kept = '' if d.get('demo_episodes', 'all') == 'all' else f" ({d['demo_episodes']})"
        lines.append(f"| {task} | `{d['bag']}` | {rec.get('episodes', '-')} ({outcomes}) | "
                     f"{d['samples']}{kept} | {d['observation_columns']} | {d['at_goal']} | "
                     f'{top} | {methods} |')
    return lines + ['']


def write_report(preset, out_dir: Path, runs, evals, paths, behavior, bags, shipped,
                 deployment, timing) -> Dict[str, Any]:
    """Write OUT/summary.json, OUT/REPORT.md and the PNGs; return the summary."""
    tasks = summarize(preset, runs, evals, behavior, out_dir)
    curves = _plot_curves(preset, runs, out_dir, tasks)
    figs = _plot_paths(preset, paths, deployment, out_dir)
    demos = demonstration_summary(preset, bags or {}, out_dir)
    targets = stats.targets_json(build_targets(preset, tasks))
    summary = {
        'preset': preset.name, 'tasks': tasks, 'targets': targets, 'timing': timing,
        'behavior_policy': dict({k: behavior[k] for k in ('source', 'fingerprint')},
                                checkpoint=display_path(behavior['checkpoint'], out_dir)),
        'eval': {'episodes': preset.eval_episodes, 'seed': preset.eval_seed,
                 'behavior_episodes': preset.behavior_episodes,
                 'actions': 'argmax', 'sampled': 'actions drawn from the policy',
                 'env': 'PyBullet (logo_agent/Bullet*-v0), sparse'},
        'shipped_policies': {k: os.path.relpath(v, out_dir) for k, v in shipped.items()},
        'deployment': None if not deployment else {
            k: deployment[k] for k in ('waypoints', 'reached', 'reason', 'wall_seconds',
                                       'commands', 'final_error', 'mode')},
        'trajectories': {
            f'{t}/{m}': {k: p[k] for k in ('reached', 'time', 'collision', 'reason')}
            for (t, m), p in paths.items()},
        'demonstrations': demos,
    }
    write_json(out_dir / 'summary.json', summary, allow_nan=False, default=str)
    lines = [f'# TurtleBot experiments in PyBullet (`logo pipeline --preset {preset.name}`)',
             '',
             'Generated by `logo_agent.experiments.report`; numbers are from this run, whatever '
             'they are.',
             '',
             f"This invocation: wall time {timing['wall_seconds'] / 60:.1f} min, CPU time "
             f"{timing['cpu_seconds'] / 60:.1f} min, {timing['workers']} worker processes, "
             f"{timing['runs_trained']} of {timing['runs_total']} runs trained (the rest "
             f'were complete), {os.cpu_count()} cores '
             f'({platform.processor() or platform.machine()}), shared machine.',
             '', *_history(timing), '',
             f"Behavior policy pi_b: {behavior['source']} "
             f"`{os.path.basename(behavior['checkpoint'])}` (TRPO, dense reward, kinematic "
             f"simulator; config fingerprint {behavior['fingerprint']}). Evaluation: "
             f'{preset.eval_episodes} episodes per policy ({preset.behavior_episodes} for the '
             f'behavior policy), waypoint seeds {preset.eval_seed}.. (the same waypoints for '
             'every policy) in PyBullet, twice: with deterministic (argmax) actions, and with '
             "actions sampled from the policy's distribution, the policy the algorithms "
             'optimise. A shipped policy is stamped with the one it does best with, which '
             'the policy node uses by default (`action_selection: auto`). The targets are '
             'judged on argmax.',
             '']
    for task in preset.tasks:
        methods = tasks[task.name]
        own = ''.join(f', {LABELS[m]} {n}' for m, n in task.method_iterations.items())
        lines += [f'## {task.name}', '',
                  f'{task.iterations} iterations per run{own} (batch 2048 unless the preset '
                  f'overrides it: {list(task.overrides) or "no overrides"}); base experiment '
                  f'`{task.base}`.', '',
                  '| method | seeds | env steps | success | collisions | time to goal [s] '
                  '| path / straight line | success, sampled | collisions, sampled |',
                  '|---|---|---:|---:|---:|---:|---:|---:|---:|']
        for method, m in methods.items():
            smp = m.get('sampled') or {}
            lines.append(
                f"| {LABELS[method]} | {len(m['seeds']) or '-'} | {m['env_steps'] or '-'} | "
                f"{_pct(m['success_rate'], m['success_rate_std'])} | "
                f"{_pct(m['collision_rate'], m['collision_rate_std'])} | "
                f"{_num(m['time_to_goal'], m['time_to_goal_std'], '{:.1f}')} | "
                f"{_num(m['path_ratio'], m['path_ratio_std'])} | "
                f"{_pct(smp.get('success_rate'), smp.get('success_rate_std'))} | "
                f"{_pct(smp.get('collision_rate'), smp.get('collision_rate_std'))} |")
        lines += ['', "± = standard deviation over seeds (of each seed's mean over the "
                  'evaluation episodes); time to goal and path ratio over successful '
                  'episodes only.', '',
                  'Interquartile mean (IQM) over seeds, with its 95% stratified-bootstrap '
                  f'interval in brackets (rliable, {stats.REPS} resamples; none from one '
                  "seed). Env steps to 90%: the first iteration whose training episodes' "
                  'success rate reached 90%; a seed that never did counts as its budget '
                  '("never"). Area under the success curve: that rate over the run\'s env '
                  'steps, 1 = every training episode succeeded from the first batch on.', '',
                  *_interval_lines(task.name, methods), '',
                  f'Targets: {TARGETS[task.name]}. A verdict is met when the whole 95% '
                  "interval lies on the target's side of the threshold, missed when it "
                  'lies wholly on the other side, inconclusive otherwise and whenever a '
                  f'method has fewer than {stats.MIN_SEEDS} seeds.', '',
                  *_target_lines([t for t in targets if t['task'] == task.name]), '']
        if task.name in curves:
            lines += [f'![learning curves]({curves[task.name]})', '',
                      'Success rate' + (' and collision rate' if task.name == 'obstacle'
                                        else '')
                      + ' of the training episodes that ended in each iteration (actions '
                      'sampled from the policy) against environment steps; mean over seeds, '
                      'band = min..max; dashed: the behavior policy evaluated with sampled '
                      'actions.', '']
        if task.name in figs:
            lines += [f'![trajectories]({figs[task.name]})', '',
                      'Paths through the waypoint sequence '
                      f'{list(map(list, trajectory_waypoints(preset, task)))} (odom frame), '
                      "driven by the policy node's tracking logic (each waypoint in a frame "
                      'anchored where tracking it began) in PyBullet; policies of seed '
                      f'{task.seeds[0]}.', '']
    lines += _demonstration_lines(demos)
    if deployment:
        lines += ['## Deployment over ROS 2', '',
                  'The shipped LOGO waypoint policy '
                  f"(`{summary['shipped_policies'].get('waypoint')}`) "
                  'in the policy node (numpy inference, 10 Hz timer) drove the sim node in '
                  'realtime mode through the waypoints '
                  f"{deployment['waypoints']}; recorded with demo_recorder and read back "
                  f"from the bag: {deployment['reached']}/{len(deployment['waypoints'])} "
                  f"waypoints reached ({deployment['reason']}), {deployment['wall_seconds']:.1f} "
                  f"s wall, {deployment['commands']} commands, final distance to the last "
                  f"waypoint {_num(deployment['final_error'], fmt='{:.3f}')} m.", '']
        if 'deployment' in figs:
            lines += ['![deployment](deployment.png)', '']
    notes = out_dir / 'NOTES.md'
    if notes.is_file():
        lines += [notes.read_text(encoding='utf-8').strip(), '']
    write_text(out_dir / 'REPORT.md', '\n'.join(lines) + '\n')
    return summary
