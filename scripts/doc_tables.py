#!/usr/bin/env python3
"""Rewrite the generated tables of the Markdown docs from the committed result files.

A doc marks a generated block with two HTML comments::

    <!-- generated: KIND SOURCE -->
    ...
    <!-- end generated -->

``KIND`` names a renderer below and ``SOURCE`` its result file, relative to the workspace
root (``targets results/summary.json``, ``sim-speed benchmarks/results/sim_speed.json``).
Everything between the two comments is the renderer's output; nothing else in a doc is
touched. Usage (from the workspace root, after ``source scripts/env.sh``)::

    python scripts/doc_tables.py            # rewrite every block of every doc
    python scripts/doc_tables.py --check    # exit 1, naming each block that is out of date

A new result file is the whole update: commit it, run the first command, commit the docs.
"""
import argparse
import csv
import json
import math
from pathlib import Path
import re
import sys
from typing import Any, Callable, Dict, Iterable, List, Optional, Sequence, Tuple

from logo_agent.experiments.plan import LABELS

ROOT = Path(__file__).resolve().parents[1]
#: The docs that may hold generated blocks (relative to the root).
DOC_GLOBS = ('README.md', 'docs/*.md', 'results/**/*.md', 'benchmarks/README.md',
             'src/*/README.md', 'src/*/*.md', 'config/README.md')
COMMAND = 'python scripts/doc_tables.py'
BLOCK = re.compile(r'(<!-- generated: (?P<key>[^>]+?) -->\n)(?P<body>.*?)(<!-- end generated -->)',
                   re.S)

Renderer = Callable[[Path], str]
RENDERERS: Dict[str, Renderer] = {}


def renderer(kind: str) -> Callable[[Renderer], Renderer]:
    """Register ``func(source_path) -> markdown`` as the renderer of ``kind``."""
    def register(func: Renderer) -> Renderer:
        RENDERERS[kind] = func
        return func
    return register


# ------------------------------------------------------------------------------------ formats


def _table(header: Sequence[str], rows: Iterable[Sequence[Any]],
           align: Optional[str] = None) -> str:
    """Return a Markdown table; ``align`` is one letter per column, ``l`` or ``r``."""
    align = align or 'l' * len(header)
    rule = ['---:' if a == 'r' else '---' for a in align]
    lines = ['| ' + ' | '.join(header) + ' |', '|' + '|'.join(rule) + '|']
    lines += ['| ' + ' | '.join(str(c) for c in row) + ' |' for row in rows]
    return '\n'.join(lines)


def _finite(value: Any) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value)


def _pct(value: Any) -> str:
    return f'{100 * value:.0f}%' if _finite(value) else '-'


def _num(value: Any, digits: int = 0) -> str:
    return f'{value:,.{digits}f}' if _finite(value) else '-'


def _minutes(seconds: Any) -> str:
    return f'{seconds / 60:.1f} min' if _finite(seconds) else '-'


def _plural(count: Any, noun: str) -> str:
    return f'{count} {noun}' + ('' if count == 1 else 's')


def _load(path: Path) -> Any:
    return json.loads(path.read_text(encoding='utf-8'))


# ------------------------------------------------------------------- TurtleBot pipeline (summary)

#: How a target's metric is written: a rate, env steps, or a fraction of the budget.
_RATE_METRICS = {'success_rate', 'sampled_success_rate', 'collision_rate'}


def _value(metric: str, value: Any, kind: str) -> str:
    if metric in _RATE_METRICS:
        return f'{100 * value:+.0f} pts' if kind == 'difference' and _finite(value) \
            else _pct(value)
    if metric == 'auc':
        return f'{value:+.2f}' if kind == 'difference' and _finite(value) else _num(value, 2)
    return f'{value:+,.0f}' if kind == 'difference' and _finite(value) else _num(value)


def _estimate(target: Dict[str, Any]) -> str:
    metric, kind = target.get('metric', ''), target.get('kind', '')
    if target.get('estimate') is None:
        return 'no run'
    text = _value(metric, target['estimate'], kind)
    if target.get('ci'):
        low, high = (_value(metric, v, kind) for v in target['ci'])
        text += f' [{low}, {high}]'
    return text


def _seeds(target: Dict[str, Any]) -> str:
    if target.get('kind') == 'binomial':
        return 'one policy'
    counts = target.get('n_seeds') or {}
    return ', '.join(f'{LABELS.get(m, m)} {n}' for m, n in counts.items()) or '-'


def _targets_table(summary: Dict[str, Any]) -> str:
    rows = []
    for t in summary['targets']:
        poi = t.get('probability_of_improvement')
        estimate = _estimate(t)
        if poi and poi.get('ci'):
            estimate += f'; P(improvement) {poi["estimate"]:.2f} [{poi["ci"][0]:.2f}, ' \
                f'{poi["ci"][1]:.2f}]'
        rows.append((t['task'], t['name'], estimate, _seeds(t), f'**{t["verdict"]}**'))
    return _table(('task', 'target', 'estimate [95% interval]', 'seeds', 'verdict'), rows)


def _run_line(summary: Dict[str, Any]) -> str:
    timing = summary.get('timing') or {}
    history = timing.get('history') or [{}]
    finished = (history[-1].get('finished') or '')[:10] or 'unknown date'
    seeds = sorted({s for task in summary['tasks'].values() for m in task.values()
                    for s in m.get('seeds') or []})
    if not seeds:
        seed_text = 'no seeds'
    elif seeds == list(range(seeds[0], seeds[-1] + 1)):
        seed_text = f'seeds {seeds[0]}-{seeds[-1]}'
    else:
        seed_text = 'seeds ' + ', '.join(str(s) for s in seeds)
    line = (f'Preset `{summary.get("preset")}`, finished {finished}: {seed_text}, '
            f'{summary["eval"]["episodes"]} evaluation episodes per policy '
            f'({summary["eval"]["actions"]} actions), {timing.get("runs_trained", "-")} runs, '
            f'{_minutes(timing.get("wall_seconds"))} wall / '
            f'{_minutes(timing.get("cpu_seconds"))} CPU on '
            f'{_plural(timing.get("workers"), "worker")}.')
    if 'targets' not in summary:
        line += (' **This summary predates the target verdicts and the current task '
                 'geometry** (the robot facing +x): its numbers are not verdicts.')
    return line


@renderer('targets')
def render_targets(path: Path) -> str:
    """Render the targets of a pipeline summary with their intervals and verdicts.

    A summary with no ``targets`` (written before the pipeline judged them) is shown as its
    per-method table, labelled as such.
    """
    summary = _load(path)
    if 'targets' not in summary:
        return _run_line(summary) + ' Mean ± std over seeds.\n\n' + _methods_table(summary)
    return _run_line(summary) + '\n\n' + _targets_table(summary)


def _mean_std(m: Dict[str, Any], key: str, unit: str) -> str:
    """``m[key]`` ± ``m[key_std]`` as a percentage (unit ``%``) or in seconds (unit ``s``)."""
    value, std = m.get(key), m.get(f'{key}_std')
    if not _finite(value):
        return '-'
    if unit == '%':
        return f'{100 * value:.0f}%' + (f' ± {100 * std:.0f}' if _finite(std) else '')
    return f'{value:.1f}' + (f' ± {std:.1f}' if _finite(std) else '') + ' s'


def _methods_table(summary: Dict[str, Any]) -> str:
    rows = []
    for task, methods in summary['tasks'].items():
        for method, m in methods.items():
            sampled = (m.get('sampled') or {}).get('success_rate')
            rows.append((task, LABELS.get(method, method), len(m.get('seeds') or []) or '-',
                         _num(m.get('env_steps')),
                         _mean_std(m, 'success_rate', '%') + (
                             f' ({_pct(sampled)})' if _finite(sampled) else ''),
                         _mean_std(m, 'collision_rate', '%'),
                         _mean_std(m, 'time_to_goal', 's')))
    return _table(('task', 'method', 'seeds', 'env steps', 'success (sampled)', 'collisions',
                   'time to goal'), rows, 'llrrrrr')


@renderer('methods')
def render_methods(path: Path) -> str:
    """Every method of a pipeline summary: success, collisions, time to goal over seeds."""
    summary = _load(path)
    return (_run_line(summary) + ' Mean ± std over seeds, argmax actions (sampled actions in '
            'brackets).\n\n' + _methods_table(summary))


@renderer('run')
def render_run(path: Path) -> str:
    """One line: a pipeline summary's preset, date, seeds, episodes and time."""
    return _run_line(_load(path))


# --------------------------------------------------------------------------------- benchmarks


def _machine(data: Dict[str, Any]) -> str:
    machine = data.get('machine')
    if isinstance(machine, dict):
        cpu = machine.get('cpu') or machine.get('processor') or machine.get('machine') or ''
        cores = machine.get('cores') or machine.get('cpus') or machine.get('cpu_count')
        return ', '.join(p for p in (cpu, f'{cores} cores' if cores else '') if p) or 'unnamed'
    return str(machine) if machine else 'unnamed'


@renderer('figure1')
def render_figure1(path: Path) -> str:
    """Render Figure 1: return at equal steps, IQM and interval, share of the expert."""
    rows = []
    with path.open(newline='', encoding='utf-8') as f:
        for r in csv.DictReader(f):
            steps = float(r['median_steps_to_80pct'])
            rows.append((r['task'], r['method'], r['seeds'], _num(float(r['equal_steps'])),
                         f'{float(r["iqm_at_equal_steps"]):,.0f} [{float(r["ci_low"]):,.0f}, '
                         f'{float(r["ci_high"]):,.0f}]',
                         f'{float(r["pct_expert"]):.0f}%', r['seeds_reaching_80pct'],
                         _num(steps)))
    return _table(('task', 'method', 'seeds', 'env steps', 'return, IQM [95% interval]',
                   '% of dense expert', 'seeds reaching 80% of expert',
                   'median steps to 80%'), rows, 'lllrrrrr')


@renderer('task-geometry')
def render_task_geometry(path: Path) -> str:
    """Waypoint TRPO and LOGO with the paper's start heading and with every waypoint ahead."""
    data = _load(path)
    rows = []
    for key, m in data['methods'].items():
        geometry, method = key.split('/')
        rows.append(({'paper': 'paper (facing +x)', 'ahead': 'ahead (facing +y)'}.get(
            geometry, geometry), LABELS.get(method, method), len(m['seeds']),
            m['steps_to_90']['text'], f'{m["never_reached"]} of {len(m["seeds"])}',
            m['auc']['text']))
    head = (f'{data["iterations"]} iterations of {data["batch_size"]} env steps. Steps to 90% '
            'training success and area under the success curve: IQM over seeds [95% '
            'stratified-bootstrap interval]; a run that never reaches 90% counts as the budget.')
    return head + '\n\n' + _table(('start heading', 'method', 'seeds', 'steps to 90%',
                                   'never reached', 'area under the success curve'), rows)


@renderer('obstacle-budget')
def render_obstacle_budget(path: Path) -> str:
    """Render the obstacle task's runs at each training budget (benchmarks/obstacle_budget.py)."""
    data = _load(path)

    def cell(entry: Dict[str, Any]) -> str:
        text = f"{_pct(entry['estimate'])} [{_pct(entry['ci'][0])}, {_pct(entry['ci'][1])}]"
        return text + (f" **{entry['verdict']}**" if 'verdict' in entry else '')
    rows = [(label, budget, len(row['seeds']), cell(row['success_rate']),
             cell(row['collision_rate']), cell(row['sampled_success_rate']),
             cell(row['sampled_collision_rate']), _num(row['entropy']['estimate'], 2))
            for label, budgets in data.items() for budget, row in budgets.items()]
    head = ('100 evaluation episodes per seed. IQM over seeds [95% stratified-bootstrap '
            'interval]; verdicts against success >= 90% and collisions <= 5%, argmax actions '
            '(fewer than 5 seeds: inconclusive). Entropy: of the final policy, at most 2.71 nats '
            '(15 actions).')
    return head + '\n\n' + _table(('runs', 'iterations', 'seeds', 'success, argmax',
                                   'collisions, argmax', 'success, sampled',
                                   'collisions, sampled', 'entropy [nats]'), rows,
                                  'lrrllllr')


@renderer('ray-vs-pool')
def render_ray_vs_pool(path: Path) -> str:
    """Render the quick preset on the local process pool and on a local Ray cluster."""
    d = _load(path)
    rows = [(name, _minutes(d[name]['wall_seconds']), _minutes(d[name]['cpu_seconds']),
             d[name]['processes']) for name in ('local', 'ray')]
    return (_table(('executor', 'wall', 'CPU', 'processes'), rows, 'lrrr')
            + f'\n\nRay / local wall time {d["wall_ratio"]:.2f} (target <= '
            f'{d["target_wall_ratio"]}); machine: {_machine(d)}; `{d["command"]}`.')


_SIM_ROWS = (('bullet_lidar', 'BulletSim, 360-beam lidar, in-process (real-time factor)', 'rtf'),
             ('bullet_no_lidar', 'BulletSim, no lidar, in-process', 'rtf'),
             ('node_lockstep', 'sim node, lockstep, driven from another process', 'rtf'),
             ('kinematic_n64', 'KinematicSim, 64 robots (robot-steps/s)', 'robot_steps_per_s'),
             ('kinematic_n1', 'KinematicSim, 1 robot (robot-steps/s)', 'robot_steps_per_s'))


@renderer('sim-speed')
def render_sim_speed(path: Path) -> str:
    """Render the simulators' real-time factors and kinematic robot-steps per second."""
    d = _load(path)
    rows = []
    for key, label, field in _SIM_ROWS:
        r = d['results'].get(key)
        if r is None:
            continue
        cpu = r.get('rtf_cpu', r.get('robot_steps_per_cpu_s'))
        target = d['targets'].get(key)
        fmt = (lambda v: f'{v:.0f}x') if field == 'rtf' else (lambda v: f'{v:.1e}')
        rows.append((label, fmt(r[field]), fmt(cpu), f'>= {fmt(target)}' if target else '-'))
    lock = d['results'].get('node_lockstep', {})
    tail = (f'\n\nLockstep round trip through the node: {lock["round_trip_ms_median"]:.2f} ms '
            f'median (p95 {lock["round_trip_ms_p95"]:.2f}).' if lock else '')
    return (_table(('benchmark', 'wall clock', 'per CPU second', 'target'), rows, 'lrrr') + tail
            + f'\n\nMeasured {d["time"][:10]} on {_machine(d)}; `{d["command"].strip()}`.')


@renderer('policy-latency')
def render_policy_latency(path: Path) -> str:
    """Policy node: odom published to cmd_vel received, and the decision's own cost."""
    d = _load(path)
    rows = [(task, f'{t["latency_ms"]["p50"]:.2f}', f'{t["latency_ms"]["p99"]:.2f}',
             f'{t["decide_ms"]["p50"]:.2f}', f'{t["decide_ms"]["p99"]:.2f}',
             f'{1000 * t["forward_ms"]["p50"]:.0f}', t['lost'])
            for task, t in d['tasks'].items()]
    targets = d['targets']
    return (_table(('task', 'latency p50 [ms]', 'latency p99 [ms]', 'decision p50 [ms]',
                    'decision p99 [ms]', 'forward pass p50 [us]', 'lost'), rows, 'lrrrrrr')
            + f'\n\nTargets: latency p99 < {targets["latency_p99_ms"]:g} ms, decision < '
            f'{targets["inference_ms"]:g} ms. {d["samples"]} samples per task; machine: '
            f'{_machine(d)}.')


_THROUGHPUT_ROWS = (
    ('update_config_over_sb3', 'update / sb3-contrib TRPO, config dtype (target 0.6)'),
    ('update_fast_over_sb3', 'update / sb3-contrib TRPO, fast settings (target 0.6)'),
    ('iteration_over_env_1core', 'iteration / 1-core stepping, config (target 1.5)'),
    ('iteration_c1_over_env_1core', 'the same, a worker collects its share whole'),
    ('iteration_fast_over_env_1core', 'iteration / 1-core stepping, fast settings (target 1.5)'),
    ('iteration_fast_c1_over_env_1core', 'the same, a worker collects its share whole'),
)


@renderer('throughput')
def render_throughput(path: Path) -> str:
    """Render the update against sb3-contrib's, and an iteration against stepping."""
    d = _load(path)
    tasks = d['tasks']
    header = ['ratio'] + [f'{name} ({t["batch"]}, {t["dtype"]})' for name, t in tasks.items()]
    rows = []
    for key, label in _THROUGHPUT_ROWS:
        cells = [f'{t[key]:.2f}' if _finite(t.get(key)) else '-' for t in tasks.values()]
        if any(c != '-' for c in cells):
            rows.append([label] + cells)
    return (_table(header, rows, 'l' + 'r' * len(tasks))
            + f'\n\n{d["repeats"]} repeats, {d["iterations"]} iterations per setting; machine: '
            f'{_machine(d)}, 1-minute load {d["load_start"]:.1f} at the start.')


@renderer('learner-ros')
def render_learner_ros(path: Path) -> str:
    """Render the learner's env steps per second, in-process and over ROS."""
    d = _load(path)
    rows = [(r['robots'], r['backend'], _num(r['learner']), _num(r['learner_iteration']))
            for r in d['rows']]
    return (_table(('robots', 'backend', 'rollout env steps/s', 'iteration env steps/s'), rows,
                   'llrr')
            + f'\n\nMedian of {d["repeats"]} runs of {d["steps"]} steps; machine: {_machine(d)}.')


@renderer('record-throughput')
def render_record_throughput(path: Path) -> str:
    """Render the recorder at multiples of a TurtleBot3's odom and scan rates."""
    d = _load(path)
    rows = [(r['storage'], f'{r["scale"]}x', _num(r['messages_per_s']),
             f'{r["mb_per_s"]:.2f}', r['drops']) for r in d['results']]
    return (_table(('storage', 'rate', 'messages/s', 'MB/s', 'dropped'), rows, 'lrrrr')
            + f'\n\n1x is {d["baseline"]}; machine: {_machine(d)}.')


# ------------------------------------------------------------------------------------ rewrite


def render(key: str, root: Path = ROOT) -> str:
    """Return the body of the block ``key`` (``KIND SOURCE``), ending in a newline."""
    kind, _, source = key.strip().partition(' ')
    if kind not in RENDERERS:
        raise KeyError(f'unknown generated block {kind!r}: expected one of {sorted(RENDERERS)}')
    path = root / source.strip()
    if not path.is_file():
        raise FileNotFoundError(f'generated block {key!r}: no source file {path}')
    return RENDERERS[kind](path).rstrip('\n') + '\n'


def regenerate(text: str, root: Path = ROOT) -> Tuple[str, List[str]]:
    """Return ``text`` with every block rewritten, and the keys of the blocks that changed."""
    changed: List[str] = []

    def replace(match: 're.Match[str]') -> str:
        body = render(match['key'], root)
        if body != match['body']:
            changed.append(match['key'])
        return match[1] + body + match[4]

    return BLOCK.sub(replace, text), changed


def docs(root: Path = ROOT) -> List[Path]:
    """Return the docs under ``root`` that hold at least one generated block."""
    found = {p for pattern in DOC_GLOBS for p in root.glob(pattern)}
    return sorted(p for p in found if '<!-- generated:' in p.read_text(encoding='utf-8'))


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--check', action='store_true',
                        help='write nothing; exit 1 when a block differs from its source')
    args = parser.parse_args(argv)
    stale = []
    for path in docs():
        text = path.read_text(encoding='utf-8')
        new, changed = regenerate(text)
        for key in changed:
            stale.append(f'{path.relative_to(ROOT)}: block "{key}"')
        if changed and not args.check:
            path.write_text(new, encoding='utf-8')
    for line in stale:
        print(('out of date: ' if args.check else 'rewrote: ') + line)
    if stale and args.check:
        print(f'run `{COMMAND}` and commit the docs')
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
