"""``logo pipeline``: the paper's TurtleBot experiments (section 6.2, appendix F) end to end.

    logo pipeline --preset quick|paper|PATH.yaml [--out results/] [--workers N]

Stages (each skipped when its output is already complete, so a re-run continues):

1. behavior policy: TRPO on the dense reward in the kinematic simulator
   (config/experiments/behavior_waypoint.yaml). The shipped ``pretrained/waypoint_behavior.pt``
   is reused when its fingerprint (experiment, env id, algorithm, iterations, env steps)
   matches that config; otherwise it is trained under ``OUT/runs/behavior``.
2. demonstrations: ``logo record-demos`` (sim node in PyBullet, policy node with the behavior
   policy, recorder) writes one rosbag2 per task under ``OUT/work/bags/``, in realtime, while
   the runs that need no demonstrations already train.
3. training runs, one per (task, method, seed), under ``OUT/work/runs/TASK/METHOD/seedS``
   (``logo train`` run directories; an interrupted run resumes from checkpoints/latest.pt).
4. evaluation of every final policy (checkpoints/latest.pt) and of the behavior policy on
   the same seeded waypoints (``eval.seed`` ..): success, collision, time to goal, path
   length over straight-line distance, with argmax actions (the policy node's default) and
   with actions sampled from the policy (as trained); cached in ``pipeline_eval.json``.
5. trajectories (behavior vs TRPO vs LOGO through a waypoint sequence, PyBullet) and
   ``OUT/REPORT.md``, ``OUT/summary.json``, PNG plots (logo_agent.report).

Methods (``METHODS``): waypoint ``logo`` (known pi_b), ``logo_demos`` (bags, discriminator),
``trpo`` (sparse), ``bc_trpo``, ``gail``, ``pofd``, ``expert_trpo`` (dense reward);
obstacle ``logo`` (censored pi_b, o(s) = first 3 dims), ``logo_demos``, ``trpo``, ``gail``,
``pofd`` (all censored). Presets live in config/pipeline/*.yaml.
"""
import concurrent.futures
import dataclasses
import hashlib
import json
import logging
import math
import multiprocessing
import os
from pathlib import Path
import shutil
import sys
import tempfile
import time
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np
import yaml

LOG = logging.getLogger('logo.pipeline')
PACKAGE = Path(__file__).resolve().parent
PRETRAINED = PACKAGE / 'pretrained'

DEMOS = ['guidance.type=demonstrations', 'guidance.path={bags}', 'guidance.checkpoint=null']
NO_GUIDANCE = ['guidance.type=none', 'guidance.checkpoint=null', 'guidance.projection=null']
# Overrides of each method over its task's base experiment (LOGO with the known pi_b).
METHODS: Dict[str, Dict[str, List[str]]] = {
    'waypoint': {
        'logo': [],
        'logo_demos': DEMOS,
        'trpo': ['algorithm.name=trpo'] + NO_GUIDANCE,
        'bc_trpo': ['algorithm.name=bc_trpo'] + DEMOS,
        'gail': ['algorithm.name=gail'] + DEMOS,
        'pofd': ['algorithm.name=pofd'] + DEMOS,
        'expert_trpo': ['algorithm.name=trpo', 'env.kwargs.reward=dense'] + NO_GUIDANCE,
    },
    'obstacle': {
        'logo': [],
        'logo_demos': DEMOS,
        'trpo': ['algorithm.name=trpo'] + NO_GUIDANCE,
        'gail': ['algorithm.name=gail'] + DEMOS,
        'pofd': ['algorithm.name=pofd'] + DEMOS,
    },
}
LABELS = {'behavior': 'behavior policy', 'logo': 'LOGO (pi_b)', 'logo_demos': 'LOGO (demos)',
          'trpo': 'TRPO (sparse)', 'bc_trpo': 'BC-TRPO', 'gail': 'GAIL', 'pofd': 'POfD',
          'expert_trpo': 'expert TRPO (dense)'}
ENV_IDS = {'waypoint': 'logo_agent/BulletWaypoint-v0', 'obstacle': 'logo_agent/BulletObstacle-v0'}
BEHAVIOR_NPZ = {'waypoint': 'waypoint_behavior.npz', 'obstacle': 'obstacle_behavior.npz'}


EVAL_METRICS = ('success_rate', 'collision_rate', 'time_to_goal', 'path_ratio')


class PipelineError(RuntimeError):
    """The pipeline cannot run (one-line message)."""


# ---------------------------------------------------------------------------- presets


@dataclasses.dataclass(frozen=True)
class TaskPlan:
    """One task of a preset."""

    name: str
    base: str                            # experiment YAML (LOGO with the known pi_b)
    iterations: int
    methods: Tuple[str, ...]
    seeds: Tuple[int, ...]
    method_seeds: Dict[str, Tuple[int, ...]]  # methods with fewer seeds
    overrides: Tuple[str, ...] = ()       # for every run of the task
    method_overrides: Dict[str, Tuple[str, ...]] = dataclasses.field(default_factory=dict)
    demo_episodes: int = 10
    # The waypoint sequence of this task's trajectory plot (None: the preset's).
    trajectory_waypoints: Optional[Tuple[Tuple[float, float], ...]] = None

    def runs(self) -> List[Tuple[str, int]]:
        return [(m, s) for m in self.methods for s in self.method_seeds.get(m, self.seeds)]


@dataclasses.dataclass(frozen=True)
class Preset:
    """A pipeline preset (config/pipeline/NAME.yaml)."""

    name: str
    tasks: Tuple[TaskPlan, ...]
    behavior_config: str
    eval_episodes: int = 30
    eval_seed: int = 1000
    trajectory_waypoints: Tuple[Tuple[float, float], ...] = (
        (0.5, 1.0), (-0.3, 1.9), (0.6, 2.6))
    deployment: bool = True
    expected_minutes: Optional[float] = None
    workers: int = 2


def config_root() -> Path:
    """Return the directory holding experiments/, pipeline/ (logo_agent's config)."""
    from logo_agent.tasks.task import config_dir
    return Path(config_dir())


def _waypoints(rows) -> Tuple[Tuple[float, float], ...]:
    out = tuple(tuple(float(v) for v in w) for w in rows)
    if not out or any(len(w) != 2 for w in out):
        raise ValueError('trajectory_waypoints: expected a list of [x, y] pairs')
    return out


def trajectory_waypoints(preset: 'Preset', task: TaskPlan) -> Tuple[Tuple[float, float], ...]:
    """Return the waypoint sequence of ``task``'s trajectory plot."""
    return task.trajectory_waypoints or preset.trajectory_waypoints


def load_preset(name_or_path: str) -> Preset:
    """Load config/pipeline/NAME.yaml (or a YAML path); one-line PipelineError when invalid."""
    path = Path(name_or_path)
    if not path.suffix:
        path = config_root() / 'pipeline' / f'{name_or_path}.yaml'
    if not path.is_file():
        known = sorted(p.stem for p in (config_root() / 'pipeline').glob('*.yaml'))
        raise PipelineError(f'preset {name_or_path!r}: no such preset (known: '
                            f'{", ".join(known)}, or a YAML path)')
    with open(path, encoding='utf-8') as f:
        data = yaml.safe_load(f) or {}
    where = f'(in {path})'
    try:
        tasks = []
        for tname, t in (data.get('tasks') or {}).items():
            if tname not in METHODS:
                raise PipelineError(f'tasks.{tname}: unknown task (known: waypoint, obstacle) '
                                    f'{where}')
            methods = tuple(t['methods'])
            bad = [m for m in methods if m not in METHODS[tname]]
            if bad:
                raise PipelineError(f'tasks.{tname}.methods: unknown {bad} (known: '
                                    f'{", ".join(METHODS[tname])}) {where}')
            seeds = tuple(int(s) for s in t.get('seeds', data.get('seeds', [0])))
            tasks.append(TaskPlan(
                name=tname, base=str(t['base']), iterations=int(t['iterations']),
                methods=methods, seeds=seeds,
                method_seeds={k: tuple(int(s) for s in v)
                              for k, v in (t.get('method_seeds') or {}).items()},
                overrides=tuple(t.get('overrides') or ()),
                method_overrides={k: tuple(v) for k, v in (t.get('method_overrides')
                                                           or {}).items()},
                demo_episodes=int(t.get('demo_episodes', 10)),
                trajectory_waypoints=_waypoints(t['trajectory_waypoints'])
                if t.get('trajectory_waypoints') else None))
        ev = data.get('eval') or {}
        preset = Preset(
            name=str(data.get('name', path.stem)), tasks=tuple(tasks),
            behavior_config=str(data.get('behavior_config',
                                         'experiments/behavior_waypoint.yaml')),
            eval_episodes=int(ev.get('episodes', 30)), eval_seed=int(ev.get('seed', 1000)),
            trajectory_waypoints=_waypoints(data.get('trajectory_waypoints',
                                                     Preset.trajectory_waypoints)),
            deployment=bool(data.get('deployment', True)),
            expected_minutes=data.get('expected_minutes'),
            workers=int(data.get('workers', 2)))
    except (KeyError, TypeError, ValueError) as exc:
        raise PipelineError(f'preset {path.name}: bad or missing key {exc} {where}') from None
    if not preset.tasks:
        raise PipelineError(f'preset {path.name}: no tasks {where}')
    return preset


def _resolve(rel: str) -> str:
    path = Path(rel)
    return str(path if path.is_absolute() else config_root() / path)


# ---------------------------------------------------------------------------- stage 1


def _fingerprint(meta: Dict[str, Any]) -> Dict[str, Any]:
    return {k: meta.get(k) for k in ('experiment', 'env_id', 'algorithm', 'iteration',
                                     'env_steps')}


def behavior_policy(preset: Preset, work: Path) -> Dict[str, Any]:
    """Return {'checkpoint', 'npz': {task: path}, 'source', 'fingerprint'} of pi_b."""
    from logo_agent.checkpoint import load_checkpoint
    from logo_agent.config import load_config

    cfg = load_config(_resolve(preset.behavior_config))
    want = {'experiment': cfg.name, 'env_id': cfg.env.id, 'algorithm': cfg.algorithm.name,
            'iteration': cfg.train.iterations,
            'env_steps': cfg.train.iterations * cfg.train.batch_size}
    digest = hashlib.sha256(json.dumps(want, sort_keys=True).encode()).hexdigest()[:12]
    shipped = PRETRAINED / 'waypoint_behavior.pt'
    if shipped.is_file() and _fingerprint(load_checkpoint(str(shipped))['meta']) == want:
        return {'checkpoint': str(shipped), 'source': 'shipped', 'fingerprint': digest,
                'npz': {t: str(PRETRAINED / n) for t, n in BEHAVIOR_NPZ.items()}}
    from logo_agent.envs.robot_eval import ship_policy
    from logo_agent.trainer import train
    run = work / 'runs' / 'behavior'
    if not _run_complete(run, cfg.train.iterations):
        LOG.info('training the behavior policy (%s): the shipped one does not match',
                 preset.behavior_config)
        train(cfg, str(run), resume=(run / 'checkpoints' / 'latest.pt').is_file())
    stem = work / 'behavior'
    stem.mkdir(parents=True, exist_ok=True)
    ship_policy(str(run / 'checkpoints' / 'latest.pt'), str(stem / 'waypoint_behavior'),
                'waypoint')
    ship_policy(str(run / 'checkpoints' / 'latest.pt'), str(stem / 'obstacle_behavior'),
                'obstacle', projection=[0, 1, 2])
    return {'checkpoint': str(stem / 'waypoint_behavior.pt'), 'source': 'trained',
            'fingerprint': digest,
            'npz': {t: str(stem / n) for t, n in BEHAVIOR_NPZ.items()}}


# ---------------------------------------------------------------------------- stage 2


def needs_bags(task: str, method: str) -> bool:
    """Whether ``method`` on ``task`` learns from the demonstration bags."""
    return any('{bags}' in s for s in METHODS[task][method])


def record_bags(task: TaskPlan, behavior: Dict[str, Any], work: Path) -> Path:
    """Return the task's demonstration bag, recording it unless complete."""
    from logo_agent.record_demos import record_demos
    out = work / 'bags' / task.name
    done = out.with_suffix('.json')
    if done.is_file() and out.is_dir():
        return out
    if out.exists():
        shutil.rmtree(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    LOG.info('recording %d %s demonstration episodes (sim node + policy node + recorder)',
             task.demo_episodes, task.name)
    summary = record_demos(str(out), task.name, task.demo_episodes, seed=7,
                           policy=behavior['npz'][task.name])
    _write_json(done, summary)
    return out


# ---------------------------------------------------------------------------- stage 3


def _run_complete(run: Path, iterations: int) -> bool:
    from logo_agent.trainer import read_metrics
    return (run / 'checkpoints' / 'latest.pt').is_file() and len(read_metrics(str(run))) \
        >= iterations


def run_overrides(task: TaskPlan, method: str, seed: int, behavior: Dict[str, Any],
                  bags: Optional[Path]) -> List[str]:
    """Return the ``key=value`` overrides of one run."""
    sets = [s.format(bags=Path(bags).resolve() if bags else None)
            for s in METHODS[task.name][method]]
    if method == 'logo':
        sets.append(f'guidance.checkpoint={behavior["checkpoint"]}')
    return [f'name={task.name}_{method}', f'train.seed={seed}',
            f'train.iterations={task.iterations}', 'train.eval_every=1000000',
            *task.overrides, *sets, *task.method_overrides.get(method, ())]


def _worker_init() -> None:
    """Training and evaluation workers yield the CPU to the realtime ROS processes."""
    try:
        os.nice(5)
    except OSError:  # not permitted: keep the priority
        pass


def _train_job(base: str, overrides: List[str], run_dir: str, iterations: int) -> str:
    """Train (or resume) one run in a worker process; return the run directory."""
    os.environ.setdefault('OMP_NUM_THREADS', '1')
    import torch
    torch.set_num_threads(1)
    logging.getLogger('logo_agent').setLevel(logging.WARNING)
    from logo_agent.config import load_config
    from logo_agent.trainer import load_run_config, train
    run = Path(run_dir)
    if (run / 'checkpoints' / 'latest.pt').is_file():
        cfg = load_run_config(run_dir, [f'train.iterations={iterations}'])
        train(cfg, run_dir, resume=True)
    else:
        if run.exists():
            shutil.rmtree(run)
        train(load_config(base, overrides), run_dir)
    return run_dir


# ---------------------------------------------------------------------------- stage 4


def load_policy(path: str, task: str):
    """Return a NumpyPolicy for ``task`` from a .npz/.pt (the task's action table filled in)."""
    from logo_agent.inference import NumpyPolicy
    from logo_agent.tasks import load_task_config
    cfg = load_task_config(task)
    policy = NumpyPolicy.load(path)
    if policy.discrete and policy.action_table is None:
        policy = policy.with_meta(action=dict(policy.meta.get('action', {}),
                                              table=cfg.action_table.tolist()))
    return policy


def evaluate(policy_path: str, task: str, episodes: int, seed: int,
             actions: str = 'argmax') -> Dict[str, Any]:
    """Episodes on the PyBullet env with waypoint seeds seed..seed+N-1.

    ``actions``: ``argmax`` (deterministic, the policy node's default) or ``sample`` (drawn
    from the policy as during training, with a generator seeded by (seed, episode)).
    """
    import gymnasium
    from logo_agent.envs.robot import register

    if actions not in ('argmax', 'sample'):
        raise ValueError(f"actions must be 'argmax' or 'sample', got {actions!r}")
    register()
    policy = load_policy(policy_path, task)
    env = gymnasium.make(ENV_IDS[task], reward='sparse')
    period = env.unwrapped.task.config.control_period
    rows = []
    try:
        for ep in range(episodes):
            obs, info = env.reset(seed=seed + ep)
            rng = np.random.default_rng((seed, ep)) if actions == 'sample' else None
            start = np.asarray(env.unwrapped.task.config.start_pose[:2], dtype=float)
            done, length, last = False, 0.0, start
            while not done:
                action = policy.act(obs) if rng is None else policy.sample(obs, rng)
                obs, _, term, trunc, info = env.step(int(action))
                done = term or trunc
                pose = np.asarray(info['pose'][:2], dtype=float)
                if last is not None:
                    length += float(np.hypot(*(pose - last)))
                last = pose
            goal = np.asarray(info['waypoint'], dtype=float)[:2]
            straight = float(np.hypot(*(goal - start)))
            rows.append({'success': bool(info['is_success']),
                         'collision': bool(info['collision']),
                         'time': info['steps'] * period, 'path': length,
                         'straight': straight})
    finally:
        env.close()
    ok = [r for r in rows if r['success']]
    return {
        'policy': policy_path, 'episodes': episodes, 'seed': seed, 'actions': actions,
        'success_rate': float(np.mean([r['success'] for r in rows])),
        'collision_rate': float(np.mean([r['collision'] for r in rows])),
        'time_to_goal': float(np.mean([r['time'] for r in ok])) if ok else math.nan,
        'path_ratio': float(np.mean([r['path'] / max(r['straight'], 1e-6) for r in ok]))
        if ok else math.nan,
    }


def _eval_job(policy_path: str, task: str, episodes: int, seed: int, out: str
              ) -> Dict[str, Any]:
    os.environ.setdefault('OMP_NUM_THREADS', '1')
    cached = _read_json(Path(out))
    key = {'policy': policy_path, 'episodes': episodes, 'seed': seed,
           'mtime': os.path.getmtime(policy_path), 'actions': ['argmax', 'sample']}
    if cached and cached.get('key') == key:
        return cached
    sampled = evaluate(policy_path, task, episodes, seed, 'sample')
    result = dict(evaluate(policy_path, task, episodes, seed), key=key,
                  sampled={k: sampled[k] for k in EVAL_METRICS})
    _write_json(Path(out), result)
    return result


# ---------------------------------------------------------------------------- stage 5


def drive_sequence(policy_path: str, task: str, waypoints: Sequence[Sequence[float]],
                   max_seconds: float = 60.0) -> Dict[str, Any]:
    """Drive PyBullet with the policy node's controller through ``waypoints`` (no ROS).

    The same tracking logic as the policy node (logo_agent.nodes.policy_controller): each
    waypoint in a frame anchored where tracking it began. Returns the path and the outcome.
    """
    from logo_agent.nodes.policy_controller import ControllerConfig, PolicyController
    from logo_agent.tasks import load_task
    from turtlebot_sim.bullet import BulletSim

    robot_task = load_task(task)
    ctrl = PolicyController(robot_task, ControllerConfig(sensor_timeout=1.0),
                            load_policy(policy_path, task))
    ctrl.set_goals([tuple(w) for w in waypoints])
    sim = BulletSim(world=robot_task.config.world, lidar=robot_task.config.uses_lidar, seed=0)
    path, collided = [], False
    try:
        state = sim.reset()
        reason = 'timeout'
        while state.time < max_seconds:
            ctrl.on_odom(state.pose[0], state.time)
            if state.scan is not None:
                ctrl.on_scan(state.scan[0], state.time)
            path.append([float(v) for v in state.pose[0][:2]])
            decision = ctrl.decide(state.time)
            if not decision.driving:
                reason = decision.reason
                break
            state = sim.step(np.array([decision.command]))
            if bool(state.collision[0]):  # as in training, a collision ends the drive
                collided, reason = True, 'collision'
                path.append([float(v) for v in state.pose[0][:2]])
                break
    finally:
        sim.close()
    return {'policy': policy_path, 'path': path, 'reason': reason,
            'reached': ctrl.goal_index, 'waypoints': [list(w) for w in waypoints],
            'collision': collided, 'time': len(path) * robot_task.config.control_period}


# ---------------------------------------------------------------------------- driver


def _write_json(path: Path, data: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix='.tmp-', dir=str(path.parent))
    with os.fdopen(fd, 'w', encoding='utf-8') as f:
        json.dump(data, f, indent=1, allow_nan=True)
        f.write('\n')
    os.replace(tmp, path)


def _read_json(path: Path) -> Optional[Any]:
    try:
        with open(path, encoding='utf-8') as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def run_pipeline(preset: Preset, out: str, workers: Optional[int] = None,
                 work: Optional[str] = None) -> Dict[str, Any]:
    """Run every stage (skipping complete ones); return the summary written to OUT."""
    from logo_agent import report

    t0, cpu0 = time.monotonic(), _cpu_seconds()
    out_dir = Path(out)
    work_dir = Path(work) if work else out_dir / 'work'
    out_dir.mkdir(parents=True, exist_ok=True)
    workers = workers or preset.workers
    behavior = behavior_policy(preset, work_dir)
    LOG.info('behavior policy: %s (%s)', behavior['checkpoint'], behavior['source'])
    bags: Dict[str, Path] = {}
    ctx = multiprocessing.get_context('spawn')
    runs: Dict[Tuple[str, str, int], Path] = {}
    with concurrent.futures.ProcessPoolExecutor(workers, mp_context=ctx,
                                                initializer=_worker_init) as pool:
        futures = {}

        def submit(with_bags: bool) -> None:
            # Longest first: obstacle runs cost about twice a waypoint run per iteration.
            for task in sorted(preset.tasks, key=lambda t: t.name != 'obstacle'):
                for method, seed in task.runs():
                    if needs_bags(task.name, method) != with_bags:
                        continue
                    run = work_dir / 'runs' / task.name / method / f'seed{seed}'
                    runs[(task.name, method, seed)] = run
                    if _run_complete(run, task.iterations):
                        continue
                    futures[pool.submit(_train_job, _resolve(task.base), run_overrides(
                        task, method, seed, behavior, bags.get(task.name)), str(run),
                        task.iterations)] = (task.name, method, seed)

        # The runs without demonstrations train while the bags are recorded (in realtime,
        # through the ROS graph: mostly waiting), then the runs that read the bags.
        submit(with_bags=False)
        try:
            for task in preset.tasks:
                if any(needs_bags(task.name, m) for m in task.methods):
                    bags[task.name] = record_bags(task, behavior, work_dir)
        except BaseException:
            for future in futures:
                future.cancel()
            raise
        submit(with_bags=True)
        trained = len(futures)
        for future in concurrent.futures.as_completed(futures):
            name = '/'.join(map(str, futures[future]))
            try:
                future.result()
            except Exception as exc:  # noqa: BLE001 - report which run failed, one line
                raise PipelineError(f'run {name} failed: {str(exc).splitlines()[0]}') from None
            LOG.info('trained %s (%.0f s since start)', name, time.monotonic() - t0)
        evals = {}
        jobs = {}
        for task in preset.tasks:
            jobs[pool.submit(_eval_job, behavior['npz'][task.name], task.name,
                             preset.eval_episodes, preset.eval_seed,
                             str(work_dir / 'behavior_eval' / f'{task.name}.json'))] = (
                task.name, 'behavior', None)
        for key, run in runs.items():
            jobs[pool.submit(_eval_job, str(run / 'checkpoints' / 'latest.pt'), key[0],
                             preset.eval_episodes, preset.eval_seed,
                             str(run / 'pipeline_eval.json'))] = key
        trajectories = {}
        for task in preset.tasks:
            wps = trajectory_waypoints(preset, task)
            for method in ('behavior', 'trpo', 'logo'):
                if method == 'behavior':
                    policy = behavior['npz'][task.name]
                elif (task.name, method, task.seeds[0]) in runs:
                    policy = str(runs[(task.name, method, task.seeds[0])] / 'checkpoints'
                                 / 'latest.pt')
                else:
                    continue
                trajectories[(task.name, method)] = pool.submit(drive_sequence, policy,
                                                                task.name, wps)
        for future in concurrent.futures.as_completed(jobs):
            evals[jobs[future]] = future.result()
        paths = {k: f.result() for k, f in trajectories.items()}
    LOG.info('evaluated %d policies (%.0f s since start)', len(evals), time.monotonic() - t0)
    shipped = ship_logo(preset, runs, evals, out_dir)
    deployment = None
    if preset.deployment and shipped.get('waypoint'):
        deployment = deployment_run(shipped['waypoint'], preset.trajectory_waypoints,
                                    work_dir / 'deployment')
    timing = {'wall_seconds': time.monotonic() - t0, 'cpu_seconds': _cpu_seconds() - cpu0,
              'workers': workers, 'runs_trained': trained, 'runs_total': len(runs)}
    history = _read_json(work_dir / 'timings.json') or []
    history.append(dict(timing, finished=time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())))
    _write_json(work_dir / 'timings.json', history)
    timing['history'] = history
    return report.write_report(preset, out_dir, runs, evals, paths, behavior, bags,
                               shipped, deployment, timing)


def ship_logo(preset: Preset, runs, evals, out_dir: Path) -> Dict[str, str]:
    """Export each task's best-evaluated LOGO (pi_b) run to OUT/policies/TASK_logo.{npz,pt}."""
    from logo_agent.envs.robot_eval import ship_policy
    shipped = {}
    for task in preset.tasks:
        cands = [(evals[k]['success_rate'], -k[2], run) for k, run in runs.items()
                 if k[0] == task.name and k[1] == 'logo' and k in evals]
        if not cands:
            continue
        best = max(cands, key=lambda c: (c[0], c[1]))[2]
        stem = out_dir / 'policies' / f'{task.name}_logo'
        stem.parent.mkdir(parents=True, exist_ok=True)
        source = best / 'checkpoints' / 'latest.pt'
        marker = stem.with_suffix('.source')
        if not (marker.is_file() and marker.read_text() == f'{source} {source.stat().st_mtime}'
                and stem.with_suffix('.npz').is_file()):
            ship_policy(str(source), str(stem), task.name)
            marker.write_text(f'{source} {source.stat().st_mtime}')
        shipped[task.name] = str(stem) + '.npz'
    return shipped


def deployment_run(policy: str, waypoints, work: Path) -> Dict[str, Any]:
    """Realtime sim node + policy node (the LOGO policy) through ``waypoints``, recorded."""
    from logo_agent.deploy import deploy
    return deploy(policy, waypoints, work)


def _cpu_seconds() -> float:
    import resource
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def add_arguments(parser) -> None:
    """Arguments of ``logo pipeline``."""
    parser.add_argument('--preset', default='quick',
                        help='quick, paper, or a preset YAML (config/pipeline/)')
    parser.add_argument('--out', default='results', help='output directory (default results)')
    parser.add_argument('--work', help='run directories, bags (default OUT/work)')
    parser.add_argument('--workers', type=int, help="parallel runs (default: the preset's)")


def run_cli(args) -> Dict[str, Any]:
    """Run ``logo pipeline`` from parsed arguments; return the summary."""
    preset = load_preset(args.preset)
    summary = run_pipeline(preset, args.out, args.workers, args.work)
    return {'report': os.path.join(args.out, 'REPORT.md'),
            'summary': os.path.join(args.out, 'summary.json'),
            'wall_seconds': round(summary['timing']['wall_seconds'], 1),
            'cpu_seconds': round(summary['timing']['cpu_seconds'], 1)}


if __name__ == '__main__':
    import argparse
    p = argparse.ArgumentParser(prog='python -m logo_agent.pipeline')
    add_arguments(p)
    logging.basicConfig(level=logging.INFO, format='%(levelname)s %(name)s: %(message)s')
    print(json.dumps(run_cli(p.parse_args())))
    sys.exit(0)
