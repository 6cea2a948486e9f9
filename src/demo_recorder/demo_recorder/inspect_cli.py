"""``ros2 run demo_recorder inspect BAG``: ``ros2 bag info`` plus a demonstration summary.

Shows files, size, storage, metadata version, duration, start/end, message count
and per-topic type, count and offered QoS, then the demonstration: aligned samples
(commands with an odom before them), episodes, goals, and an action histogram
(over the rows of ``--action-table`` when given, else over distinct commands).
``--repair`` first rebuilds a bag whose recorder was killed (see bagio.repair_bag).
``--task NAME`` (or a task YAML) shows what a training run would extract: for a bag
without goals, the hindsight segments (start, goal in the start frame, length in
samples, seconds and metres, why each ends), the action histogram over the task's
table, the share of commands far from every action, and the dropped samples per reason
(see :mod:`demo_recorder.hindsight`); for a bag with goals, each goal episode (goal,
samples, distance from the goal at its first and last sample) and what training does with
it: kept by ``demo_episodes: all``, by ``reached`` too, or dropped as a stop goal (see
:mod:`demo_recorder.goal_episodes`). No ROS graph is needed. Exit status 1 with a
one-line error on stderr when the bag is unreadable or holds no usable demonstration
(the bag info is still printed).
"""
import argparse
import collections
import dataclasses
import datetime
import json
from pathlib import Path
import sys
from typing import Any, Dict, List, Optional

from demo_recorder.bagio import repair_bag
from demo_recorder.goal_episodes import (
    goal_episodes, GoalEpisode, NOT_REACHED, REACHED, STARTS_AT_GOAL,
)
from demo_recorder.hindsight import (
    hindsight_segments, HindsightReport, HindsightRules, load_task_parameters, TaskFileError,
)
from demo_recorder.reader import (
    bag_info, BagError, BagInfo, detect_namespace, iter_aligned_samples, nearest_action,
    TopicNames,
)
import numpy as np
import yaml


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='ros2 run demo_recorder inspect',
        description='Show storage, duration, topics, types and counts of a rosbag2, plus a '
                    'demonstration summary (samples, action histogram, goals).')
    parser.add_argument('bag', help='rosbag2 directory (or .mcap/.db3 file)')
    parser.add_argument('--repair', action='store_true',
                        help='rebuild an unfinalised bag (recorder killed) before inspecting; '
                             'the original is kept as BAG.orig')
    parser.add_argument('--action-table', metavar='YAML',
                        help='YAML file with an action_table: [[v, omega], ...] (e.g. a task '
                             'config) for the action histogram')
    parser.add_argument('--task', metavar='NAME',
                        help='robot task (waypoint, obstacle, or a task YAML): show the '
                             'segments, actions and drops a training run would extract '
                             '(config/tasks/NAME.yaml supplies the action table, tolerance, '
                             'episode length and waypoint geometry)')
    parser.add_argument('--namespace', default=None,
                        help='namespace of the demo topics (default: detected from the bag: '
                             'the one NS with NS/odom when there is no /odom)')
    parser.add_argument('--json', action='store_true', help='print one JSON object instead')
    return parser


def load_action_table(path: str) -> np.ndarray:
    """Read the first ``action_table`` (or ``actions``) list of (v, omega) rows in a YAML file."""
    try:
        data = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise BagError(f'{path}: cannot read action table ({" ".join(str(exc).split())})')

    def find(node: Any) -> Optional[Any]:
        if isinstance(node, dict):
            for key in ('action_table', 'actions'):
                if key in node:
                    return node[key]
            for value in node.values():
                found = find(value)
                if found is not None:
                    return found
        return None

    rows = data if isinstance(data, list) else find(data)
    try:
        table = np.asarray(rows, dtype=np.float64)
    except (TypeError, ValueError):
        table = np.zeros((0,))
    if table.ndim != 2 or table.shape[1] != 2 or not len(table):
        raise BagError(f'{path}: no action_table of [v, omega] rows found')
    return table


def demo_summary(bag: str, topics: TopicNames,
                 table: Optional[np.ndarray] = None) -> Dict[str, Any]:
    """Summarise one bag: samples, episodes, goals, action histogram."""
    commands: List[np.ndarray] = []
    goals: List[List[float]] = []
    episodes = set()
    with_goal = with_scan = 0
    for sample in iter_aligned_samples(bag, topics):
        commands.append(sample.command)
        episodes.add(sample.episode)
        with_scan += sample.scan is not None
        if sample.goal is not None:
            with_goal += 1
            goal = [round(float(v), 3) for v in sample.goal]
            if not goals or goals[-1] != goal:
                goals.append(goal)
    array = np.stack(commands)
    summary: Dict[str, Any] = {
        'samples': len(commands), 'episodes': len(episodes),
        'samples_with_goal': with_goal, 'samples_with_scan': with_scan, 'goals': goals,
        'v_range': [float(array[:, 0].min()), float(array[:, 0].max())],
        'omega_range': [float(array[:, 1].min()), float(array[:, 1].max())],
    }
    if table is not None:
        index = nearest_action(array, table)
        counts = np.bincount(index, minlength=len(table))
        summary['action_histogram'] = [
            {'action': int(i), 'v': float(table[i, 0]), 'omega': float(table[i, 1]),
             'count': int(c)} for i, c in enumerate(counts)]
    else:
        rounded = collections.Counter((round(float(v), 3), round(float(w), 3))
                                      for v, w in array)
        summary['action_histogram'] = [{'v': v, 'omega': w, 'count': c}
                                       for (v, w), c in rounded.most_common(15)]
        summary['distinct_commands'] = len(rounded)
    return summary


def hindsight_summary(report: HindsightReport, table: np.ndarray) -> Dict[str, Any]:
    """JSON-able view of a hindsight report: segments, drops, actions."""
    counts = (report.action_counts if report.action_counts is not None
              else np.zeros(len(table), dtype=np.int64))
    return {
        'odom_messages': report.odom_messages, 'drives': report.drives,
        'samples': report.samples, 'far_commands': report.far_commands,
        'far_share': report.far_share,
        'dropped': {reason: count for reason, count in report.dropped.items() if count},
        'segments': [{
            'index': seg.index, 'drive': seg.drive,
            'start': [round(float(v), 3) for v in seg.start],
            'goal_ahead': [round(v, 3) for v in seg.goal_ahead],
            'samples': len(seg.samples), 'seconds': round(seg.seconds, 3),
            'metres': round(seg.distance, 3), 'path_metres': round(seg.path_length, 3),
            'end': seg.end} for seg in report.segments],
        'action_histogram': [
            {'action': int(i), 'v': float(table[i, 0]), 'omega': float(table[i, 1]),
             'count': int(c)} for i, c in enumerate(counts)],
    }


def format_hindsight(summary: Dict[str, Any], task: str) -> List[str]:
    lines = ['', f'Training extract (task {task}, hindsight goals: no goal_pose in the bag):',
             f'  odom samples:    {summary["odom_messages"]} in {summary["drives"]} drive(s); '
             f'{summary["samples"]} kept in {len(summary["segments"])} segment(s)',
             f'  segments:        {"#":<4}{"start x, y [m], yaw [rad]":<30}'
             f'{"goal ahead, left [m]":<22}{"samples":>7}{"seconds":>9}{"metres":>8}  ends at']
    for seg in summary['segments']:
        x, y, yaw = seg['start']
        ahead, left = seg['goal_ahead']
        start = f'{x:+7.3f}, {y:+7.3f}, {yaw:+6.3f}'
        goal = f'{ahead:+6.3f}, {left:+6.3f}'
        lines.append(f'                   {seg["index"]:<4d}{start:<30}{goal:<22}'
                     f'{seg["samples"]:>7d}{seg["seconds"]:>9.1f}{seg["metres"]:>8.2f}  '
                     f'{seg["end"]}')
    lines.append('  dropped:         ' + (', '.join(
        f'{count} {reason}' for reason, count in summary['dropped'].items()) or 'none'))
    lines.append(f'  far commands:    {summary["far_commands"]} '
                 f'({100 * summary["far_share"]:.1f}% of the kept samples are more than one '
                 'grid step from every action)')
    lines.append('  action histogram:')
    total = max(1, summary['samples'])
    for row in summary['action_histogram']:
        bar = '#' * int(round(40 * row['count'] / total))
        lines.append(f'    #{row["action"]:<3d} v={row["v"]:+.3f} omega={row["omega"]:+.3f} '
                     f'{row["count"]:7d} {bar}')
    return lines


def goal_episode_summary(episodes: List[GoalEpisode]) -> Dict[str, Any]:
    """JSON-ready goal episodes and what each ``demo_episodes`` choice keeps of them."""
    def total(outcomes):
        chosen = [e for e in episodes if e.outcome in outcomes]
        return {'episodes': len(chosen), 'samples': sum(e.samples for e in chosen)}

    return {'episodes': [dataclasses.asdict(e) for e in episodes],
            'all': total((REACHED, NOT_REACHED)), 'reached': total((REACHED,)),
            'dropped_stop_goals': total((STARTS_AT_GOAL,))}


def format_goal_episodes(summary: Dict[str, Any], task: str) -> List[str]:
    lines = ['', f'Training extract (task {task}, goal episodes):',
             f'  {"episode":<9}{"goal x, y [m]":<18}{"samples":>7}{"start [m]":>11}'
             f'{"end [m]":>9}  outcome']
    for e in summary['episodes']:
        goal = f'{e["goal"][0]:+6.3f}, {e["goal"][1]:+6.3f}'
        outcome = ('dropped (a stop goal)' if e['outcome'] == STARTS_AT_GOAL
                   else e['outcome'])
        lines.append(f'  {e["index"]:<9d}{goal:<18}{e["samples"]:>7d}'
                     f'{e["start_distance"]:>11.3f}{e["end_distance"]:>9.3f}  {outcome}')
    every, reached, stops = summary['all'], summary['reached'], summary['dropped_stop_goals']
    lines += [f'  demo_episodes all:     {every["episodes"]} episodes, {every["samples"]} '
              'samples',
              f'  demo_episodes reached: {reached["episodes"]} episodes, '
              f'{reached["samples"]} samples',
              f'  dropped:               {stops["episodes"]} episodes that start at their '
              f'goal ({stops["samples"]} samples)']
    return lines


def _has_goals(info: BagInfo, topics: TopicNames) -> bool:
    goal = topics.resolve('goal')
    return any(t.name == goal and t.count > 0 for t in info.topics)


def _size(num: float) -> str:
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if num < 1024 or unit == 'GiB':
            return f'{num:.1f} {unit}'
        num /= 1024
    return f'{num:.1f} GiB'


def _when(nanoseconds: int) -> str:
    moment = datetime.datetime.fromtimestamp(nanoseconds * 1e-9, datetime.timezone.utc)
    return f'{moment:%b %d %Y %H:%M:%S}.{moment.microsecond // 1000:03d} ' \
           f'({nanoseconds * 1e-9:.9f})'


def format_info(info: BagInfo) -> List[str]:
    lines = [f'Files:             {", ".join(Path(f).name for f in info.files)}',
             f'Bag size:          {_size(info.size_bytes)}',
             f'Storage id:        {info.storage}',
             f'Metadata version:  {info.version if info.version is not None else "-"}',
             f'ROS Distro:        {info.ros_distro or "-"}',
             f'Duration:          {info.duration:.9f}s']
    if info.message_count:
        lines += [f'Start:             {_when(info.start_ns)}',
                  f'End:               {_when(info.end_ns)}']
    lines.append(f'Messages:          {info.message_count}')
    width = max([len(t.name) for t in info.topics] + [1])
    for i, topic in enumerate(info.topics):
        head = 'Topic information: ' if i == 0 else ' ' * 19
        qos = f' | QoS: {", ".join(topic.offered_qos)}' if topic.offered_qos else ''
        lines.append(f'{head}Topic: {topic.name:<{width}} | Type: {topic.msgtype} | '
                     f'Count: {topic.count} | Serialization Format: '
                     f'{topic.serialization_format}{qos}')
    if not info.topics:
        lines.append('Topic information: none')
    return lines


def format_summary(summary: Dict[str, Any]) -> List[str]:
    lines = ['', 'Demonstration:',
             f'  samples:         {summary["samples"]} ({summary["samples_with_goal"]} with a '
             f'goal, {summary["samples_with_scan"]} with a scan)',
             f'  episodes:        {summary["episodes"]}',
             f'  v range:         {summary["v_range"][0]:.3f} .. {summary["v_range"][1]:.3f} m/s',
             f'  omega range:     {summary["omega_range"][0]:.3f} .. '
             f'{summary["omega_range"][1]:.3f} rad/s',
             f'  goals:           {len(summary["goals"])}']
    lines += [f'    ({g[0]:.3f}, {g[1]:.3f}, yaw {g[2]:.3f})' for g in summary['goals'][:20]]
    lines.append('  action histogram:')
    total = max(1, summary['samples'])
    for row in summary['action_histogram']:
        label = f'#{row["action"]:<3d}' if 'action' in row else '    '
        bar = '#' * int(round(40 * row['count'] / total))
        lines.append(f'    {label} v={row["v"]:+.3f} omega={row["omega"]:+.3f} '
                     f'{row["count"]:7d} {bar}')
    return lines


def main(args: Optional[List[str]] = None) -> int:
    argv = sys.argv[1:] if args is None else args
    options = build_parser().parse_args(argv)
    try:
        if options.repair:
            report = repair_bag(options.bag)
            sys.stderr.write(f'inspect: repaired {report.path}: {report.messages} messages '
                             f'recovered, original kept at {report.original}\n')
        info = bag_info(options.bag)
        params = load_task_parameters(options.task) if options.task else None
        if options.action_table:
            table = load_action_table(options.action_table)
        else:
            table = params.action_table if params is not None else None
        namespace = (options.namespace if options.namespace is not None
                     else detect_namespace(options.bag))
        topics = TopicNames(namespace=namespace)
        hindsight: Optional[Dict[str, Any]] = None
        summary: Optional[Dict[str, Any]] = None
        episodes: Optional[Dict[str, Any]] = None
        problem = None
        try:
            if params is not None and not _has_goals(info, topics):
                report = hindsight_segments(options.bag, HindsightRules.for_task(params),
                                            topics, table)
                hindsight = hindsight_summary(report, table)
                if not report.segments:
                    problem = (f'{options.bag}: no usable segment in the drive '
                               f'({report.summary()}); drive at least a metre between pauses')
            else:
                summary = demo_summary(options.bag, topics, table)
                if params is not None:
                    episodes = goal_episode_summary(goal_episodes(options.bag, params, topics))
                    if not episodes['all']['episodes']:
                        problem = (f'{options.bag}: no goal episode to learn from (every one '
                                   'starts at its goal)')
        except BagError as exc:
            problem = str(exc)
    except (BagError, TaskFileError) as exc:
        sys.stderr.write(f'inspect: {exc}\n')
        return 1
    if options.json:
        print(json.dumps({'info': {
            'path': info.path, 'storage': info.storage, 'files': list(info.files),
            'size_bytes': info.size_bytes, 'version': info.version,
            'ros_distro': info.ros_distro, 'duration': info.duration,
            'start_ns': info.start_ns, 'end_ns': info.end_ns,
            'message_count': info.message_count,
            'topics': [{'name': t.name, 'type': t.msgtype, 'count': t.count,
                        'offered_qos': list(t.offered_qos)} for t in info.topics]},
            'demonstration': summary, 'hindsight': hindsight, 'goal_episodes': episodes,
            'problem': problem}))
    else:
        lines = format_info(info)
        if hindsight is not None:
            lines += format_hindsight(hindsight, options.task)
        elif summary is not None:
            lines += format_summary(summary)
            if episodes is not None:
                lines += format_goal_episodes(episodes, options.task)
        else:
            lines += ['', f'Demonstration: none ({problem})']
        print('\n'.join(lines))
    if problem:
        sys.stderr.write(f'inspect: {problem}\n')
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
