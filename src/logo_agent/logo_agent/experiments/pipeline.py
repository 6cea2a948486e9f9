"""``logo pipeline``: the paper's TurtleBot experiments (section 6.2, appendix F) end to end.

    logo pipeline --preset quick|paper|PATH.yaml [--out results/] [--workers N]
                  [--seeds 100-104] [--executor local|ray] [--address HOST:PORT]
                  [--storage DIR]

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
   Each run is evaluated as soon as it has trained, and the deployment run (the best
   waypoint LOGO policy in the policy node, realtime sim node) starts once every waypoint
   LOGO run is evaluated, while the other runs still train.
5. trajectories (behavior vs TRPO vs LOGO through a waypoint sequence, PyBullet) and
   ``OUT/REPORT.md``, ``OUT/summary.json``, PNG plots (logo_agent.experiments.report).

Methods (``METHODS``): waypoint ``logo`` (known pi_b), ``logo_demos`` (bags, discriminator),
``trpo`` (sparse), ``bc_trpo``, ``gail``, ``pofd``, ``expert_trpo`` (dense reward);
obstacle ``logo`` (censored pi_b, o(s) = first 3 dims), ``logo_demos``, ``trpo``, ``gail``,
``pofd`` (all censored). Presets live in config/pipeline/*.yaml.
"""
import concurrent.futures
import ctypes
import hashlib
import json
import logging
import multiprocessing
import os
from pathlib import Path
import resource
import shutil
import signal
import sys
import threading
import time
from typing import Any, Dict, List, Optional, Sequence, Tuple

from logo_agent.core.checkpoint import load_checkpoint
from logo_agent.core.config import load_config
from logo_agent.core.fileio import file_digest, read_json, write_json
from logo_agent.core.inference import NumpyPolicy
from logo_agent.core.paths import PRETRAINED_DIR
from logo_agent.envs.robot import register
from logo_agent.envs.vector import InProcessEnvs
from logo_agent.experiments import report
from logo_agent.experiments.deploy import deploy
from logo_agent.experiments.plan import (
    BEHAVIOR_NPZ, ENV_IDS, EVAL_METRICS, load_preset, needs_bags, parse_seeds, PipelineError,
    Preset, resolve, run_overrides, TaskPlan, trajectory_waypoints, with_seeds,
)
from logo_agent.experiments.record_demos import record_demos
from logo_agent.experiments.ship import choose_action_selection, ship_policy
from logo_agent.tasks import load_task, load_task_config
from logo_agent.tasks.controller import ControllerConfig, PolicyController
from logo_agent.training import evaluation
from logo_agent.training.rundir import load_run_config, read_metrics
from logo_agent.training.trainer import train
import numpy as np
import torch


LOG = logging.getLogger('logo.pipeline')
#: Robots (episodes at a time) of an evaluation's PyBullet world.
EVAL_ROBOTS = 4

# ---------------------------------------------------------------------------- stage 1


def _fingerprint(meta: Dict[str, Any]) -> Dict[str, Any]:
    return {k: meta.get(k) for k in ('experiment', 'env_id', 'algorithm', 'iteration',
                                     'env_steps', 'task_frame')}


def behavior_policy(preset: Preset, work: Path) -> Dict[str, Any]:
    """Return {'checkpoint', 'npz': {task: path}, 'source', 'fingerprint'} of pi_b."""
    cfg = load_config(resolve(preset.behavior_config))
    want = {'experiment': cfg.name, 'env_id': cfg.env.id, 'algorithm': cfg.algorithm.name,
            'iteration': cfg.train.iterations,
            'env_steps': cfg.train.iterations * cfg.train.batch_size,
            'task_frame': load_task_config(cfg.env.task, dict(cfg.env.kwargs).get(
                'task_overrides')).frame}
    digest = hashlib.sha256(json.dumps(want, sort_keys=True).encode()).hexdigest()[:12]
    shipped = PRETRAINED_DIR / 'waypoint_behavior.pt'
    if shipped.is_file() and _fingerprint(load_checkpoint(str(shipped))['meta']) == want:
        return {'checkpoint': str(shipped), 'source': 'shipped', 'fingerprint': digest,
                'npz': {t: str(PRETRAINED_DIR / n) for t, n in BEHAVIOR_NPZ.items()}}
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


def record_bags(task: TaskPlan, behavior: Dict[str, Any], work: Path) -> Path:
    """Return the task's demonstration bag, recording it unless complete."""
    out = work / 'bags' / task.name
    done = out.with_suffix('.json')
    world = task.demo_world or load_task_config(task.name).world
    if done.is_file() and out.is_dir():
        recorded = read_json(done) or {}
        if (recorded.get('episodes'), recorded.get('world')) == (task.demo_episodes, world):
            return out
        # A bag of other settings: record it again (runs that learnt from the old one are
        # the user's to remove; their run directories say which bag in config.yaml).
        LOG.warning('the %s bag was recorded with %s episodes in the world %s; the preset '
                    'asks for %d in %s: recording it again', task.name,
                    recorded.get('episodes'), recorded.get('world'), task.demo_episodes, world)
    if out.exists():
        shutil.rmtree(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    LOG.info('recording %d %s demonstration episodes (sim node + policy node + recorder)%s',
             task.demo_episodes, task.name,
             f' in the world {task.demo_world}' if task.demo_world else '')
    summary = record_demos(str(out), task.name, task.demo_episodes, seed=7,
                           policy=behavior['npz'][task.name], world=world)
    write_json(done, summary)
    return out


# ---------------------------------------------------------------------------- stage 3


def _run_complete(run: Path, iterations: int) -> bool:
    return (run / 'checkpoints' / 'latest.pt').is_file() and len(read_metrics(str(run))) \
        >= iterations


def _worker_init() -> None:
    """Set up a pool worker: it yields the CPU, and it dies with the pipeline.

    The workers yield the CPU to the realtime ROS processes. A worker is busy for minutes
    in one run and reads nothing from its parent meanwhile, so a pipeline killed with
    SIGTERM would leave it training on; on Linux the kernel sends it SIGTERM when its
    parent dies (PR_SET_PDEATHSIG).
    """
    try:
        os.nice(5)
    except OSError:  # not permitted: keep the priority
        pass
    if sys.platform.startswith('linux'):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG
        if os.getppid() == 1:  # the parent died before prctl took effect
            os._exit(1)


#: The settings of a run that name a file of the work directory: a resumed run takes them
#: from the plan, not from its config.yaml, whose paths are where the run started (another
#: checkout or machine, for a preset run in chunks).
RELOCATABLE = ('guidance.path', 'guidance.checkpoint')


def _train_job(base: str, overrides: List[str], run_dir: str, iterations: int) -> str:
    """Train (or resume) one run in a worker process; return the run directory."""
    os.environ.setdefault('OMP_NUM_THREADS', '1')
    torch.set_num_threads(1)
    logging.getLogger('logo_agent').setLevel(logging.WARNING)
    run = Path(run_dir)
    if (run / 'checkpoints' / 'latest.pt').is_file():
        paths = [o for o in overrides if o.split('=', 1)[0] in RELOCATABLE]
        cfg = load_run_config(run_dir, [*paths, f'train.iterations={iterations}'])
        train(cfg, run_dir, resume=True)
    else:
        if run.exists():
            shutil.rmtree(run)
        train(load_config(base, overrides), run_dir)
    return run_dir


# ---------------------------------------------------------------------------- stage 4


def load_policy(path: str, task: str):
    """Return a NumpyPolicy for ``task`` from a .npz/.pt (the task's action table filled in)."""
    cfg = load_task_config(task)
    policy = NumpyPolicy.load(path)
    if policy.discrete and policy.action_table is None:
        policy = policy.with_meta(action=dict(policy.meta.get('action', {}),
                                              table=cfg.action_table.tolist()))
    return policy


def evaluate(policy_path: str, task: str, episodes: int, seed: int,
             actions: str = 'argmax', env_kwargs: Optional[Dict[str, Any]] = None
             ) -> Dict[str, Any]:
    """Summarise episodes on the PyBullet env with waypoint seeds seed..seed+N-1.

    ``actions``: ``argmax`` (deterministic, the policy node's default) or ``sample`` (drawn
    from the policy as during training); see :mod:`logo_agent.training.evaluation`.
    ``env_kwargs`` go to each env's ``gymnasium.make`` after the sparse reward (e.g.
    ``backend_kwargs``).
    """
    if actions not in evaluation.ACTIONS:
        raise ValueError(f"actions must be 'argmax' or 'sample', got {actions!r}")
    register()
    policy = load_policy(policy_path, task)
    # Up to EVAL_ROBOTS episodes at a time, the robots in one PyBullet world: the same rows
    # as one robot alone, episode after episode, for about 11% less CPU (a robot's physics
    # step costs about half in a shared world; an evaluation step is half physics).
    envs = InProcessEnvs(ENV_IDS[task], {'reward': 'sparse', **(env_kwargs or {})},
                         max(1, min(EVAL_ROBOTS, episodes)))
    try:
        rows = evaluation.evaluate_side_by_side(policy, envs, episodes, seed, actions=actions)
    finally:
        envs.close()
    return {'policy': policy_path, 'seed': seed, 'actions': actions,
            **evaluation.summarize(rows)}


def eval_key(policy_path: str, episodes: int, seed: int) -> Dict[str, Any]:
    """Return the key a cached evaluation (``pipeline_eval.json``) of this policy carries.

    Keyed by the policy's bytes, not its path or time stamp: run directories move between
    machines and checkouts (a preset run in chunks), and an unchanged policy keeps its
    evaluation.
    """
    return {'sha256': file_digest(policy_path), 'episodes': episodes, 'seed': seed,
            'actions': ['argmax', 'sample']}


def _eval_job(policy_path: str, task: str, episodes: int, seed: int, out: str
              ) -> Dict[str, Any]:
    os.environ.setdefault('OMP_NUM_THREADS', '1')
    cached = read_json(Path(out))
    key = eval_key(policy_path, episodes, seed)
    if cached and cached.get('key') == key:
        return cached
    sampled = evaluate(policy_path, task, episodes, seed, 'sample')
    result = dict(evaluate(policy_path, task, episodes, seed), key=key,
                  sampled={k: sampled[k] for k in EVAL_METRICS})
    write_json(Path(out), result)
    return result


# ---------------------------------------------------------------------------- stage 5


def drive_sequence(policy_path: str, task: str, waypoints: Sequence[Sequence[float]],
                   max_seconds: float = 60.0) -> Dict[str, Any]:
    """Drive PyBullet with the policy node's controller through ``waypoints`` (no ROS).

    The same tracking logic as the policy node (logo_agent.tasks.controller): each
    waypoint in a frame anchored where tracking it began. Returns the path and the outcome.
    """
    from turtlebot_sim.bullet import BulletSim  # lazy: pybullet prints a banner on import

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


class _Jobs:
    """The pool's work, at most ``slots`` jobs at a time, the most urgent first.

    Evaluations and trajectories (seconds each, and what the deployment run waits for) go
    before the training runs still waiting. Of those, the ``FIRST`` ones (the runs the
    deployment run waits for: it drives in realtime, nearly idle, beside the training that
    is left) go first, then the others longest first (by their ``cost``; in
    the order they were added at equal cost), however late they were added: runs that wait
    for the demonstration bags join the queue by their length, and the last runs to finish
    are short ones, so both cores stay busy to the end. So a finished run is judged while
    the others train, and the cores never idle while work is left. Submitting everything at
    once would queue each evaluation behind every training run (the pool is first in, first
    out).
    """

    URGENT, FIRST, TRAIN = 0, 1, 2

    def __init__(self, pool: Any, slots: int) -> None:
        self.pool, self.slots = pool, slots
        self.waiting: List[Tuple[int, float, int, Tuple[Any, ...], Any, tuple]] = []
        self.running: Dict[Any, Tuple[Any, ...]] = {}
        self._order = 0

    def add(self, urgency: int, key: Tuple[Any, ...], fn: Any, *args: Any,
            cost: float = 0.0) -> None:
        """Queue ``fn(*args)``: by urgency, then the highest ``cost``, then first added."""
        self._order += 1
        self.waiting.append((urgency, -float(cost), self._order, key, fn, args))
        self.waiting.sort(key=lambda job: job[:3])

    def busy(self) -> bool:
        return bool(self.waiting or self.running)

    def finished(self, timeout: Optional[float]) -> List[Tuple[Tuple[Any, ...], Any]]:
        """Fill the free slots, wait up to ``timeout`` s; return the (key, future)s done."""
        while self.waiting and len(self.running) < self.slots:
            _, _, _, key, fn, args = self.waiting.pop(0)
            self.running[self.pool.submit(fn, *args)] = key
        if not self.running:
            if timeout:
                time.sleep(timeout)
            return []
        done, _ = concurrent.futures.wait(list(self.running), timeout=timeout,
                                          return_when=concurrent.futures.FIRST_COMPLETED)
        return [(self.running.pop(future), future) for future in done]

    def cancel(self) -> None:
        self.waiting.clear()
        for future in self.running:
            future.cancel()


class _Background:
    """One call on a thread of this process (a realtime ROS stage beside the pool)."""

    def __init__(self, fn: Any, *args: Any) -> None:
        self.result: Any = None
        self.error: Optional[BaseException] = None
        self._thread = threading.Thread(target=self._run, args=(fn, args), daemon=True)
        self._thread.start()

    def _run(self, fn: Any, args: tuple) -> None:
        try:
            self.result = fn(*args)
        except BaseException as exc:  # noqa: B902 - handed to the main thread by get()
            self.error = exc

    def done(self) -> bool:
        return not self._thread.is_alive()

    def wait(self, timeout: Optional[float]) -> None:
        self._thread.join(timeout)

    def get(self) -> Any:
        self._thread.join()
        if self.error is not None:
            raise self.error
        return self.result


def _executor(kind: str, workers: int, address: Optional[str]) -> Tuple[Any, int]:
    """Return the pool the jobs run on and how many run at a time.

    ``local`` (the default): ``workers`` processes of this machine. ``ray``: Ray tasks of 1
    CPU on the cluster at ``address`` (or a local one), as many at a time as it has CPUs
    unless ``workers`` is given (:mod:`logo_agent.experiments.ray_engine`).
    """
    if kind == 'local':
        pool = concurrent.futures.ProcessPoolExecutor(
            workers, mp_context=multiprocessing.get_context('spawn'), initializer=_worker_init)
        return pool, workers
    if kind != 'ray':
        raise PipelineError(f"--executor must be 'local' or 'ray', got {kind!r}")
    try:
        # lazy: Ray is an optional extra, imported only for --executor ray
        from logo_agent.experiments import ray_engine
    except ImportError:
        raise PipelineError('--executor ray needs Ray: pip install -r '
                            'requirements-extras.txt') from None
    try:
        pool = ray_engine.RayExecutor(address)
    except ray_engine.RayEngineError as err:
        raise PipelineError(str(err)) from None
    return pool, workers or ray_engine.cluster_cpus()


def run_pipeline(preset: Preset, out: str, workers: Optional[int] = None,
                 work: Optional[str] = None, executor: str = 'local',
                 address: Optional[str] = None) -> Dict[str, Any]:
    """Run every stage (skipping complete ones); return the summary written to OUT.

    The stages overlap where their inputs allow: the demonstration bags are recorded (in
    realtime, through the ROS graph: mostly waiting) while the runs that need none train;
    each run is evaluated as soon as it has trained; the deployment run drives the best
    waypoint LOGO policy as soon as every waypoint LOGO run is evaluated, while the rest
    train. ``executor``: where the training, evaluation and trajectory jobs run (``local``
    processes, or ``ray`` tasks: see :func:`_executor`); the realtime ROS stages (bags,
    deployment) stay on this machine.
    """
    t0, cpu0 = time.monotonic(), _cpu_seconds()
    out_dir = Path(out)
    work_dir = Path(work) if work else out_dir / 'work'
    out_dir.mkdir(parents=True, exist_ok=True)
    if executor == 'local':
        workers = workers or preset.workers
    behavior = behavior_policy(preset, work_dir)
    LOG.info('behavior policy: %s (%s)', behavior['checkpoint'], behavior['source'])
    runs: Dict[Tuple[str, str, int], Path] = {}
    evals: Dict[Tuple[Any, ...], Dict[str, Any]] = {}
    paths: Dict[Tuple[str, str], Dict[str, Any]] = {}
    bags: Dict[str, Path] = {}
    trained = 0
    tasks = {task.name: task for task in preset.tasks}
    # The trajectory plot's policies: seed 0 (the task's first seed) of these methods.
    drive = {(task.name, method, task.seeds[0]): (task.name, method)
             for task in preset.tasks for method in ('trpo', 'logo')
             if method in task.methods}
    deploy_task = 'waypoint' if preset.deployment and 'waypoint' in tasks else None
    deployment: Optional[_Background] = None
    pool, workers = _executor(executor, workers, address)
    with pool:
        jobs = _Jobs(pool, workers)

        def judge(key: Tuple[Any, ...], policy: str, out_json: Path) -> None:
            task = key[0]
            episodes = preset.behavior_episodes if key[1] == 'behavior' \
                else preset.eval_episodes
            jobs.add(jobs.URGENT, ('eval',) + key, _eval_job, policy, task,
                     episodes, preset.eval_seed, str(out_json))
            if key in drive:
                jobs.add(jobs.URGENT, ('drive',) + key, drive_sequence, policy, task,
                         trajectory_waypoints(preset, tasks[task]))

        def queue_runs(with_bags: bool, bags: Dict[str, Path]) -> None:
            for task in preset.tasks:
                for method, seed in task.runs():
                    if needs_bags(task.name, method) != with_bags:
                        continue
                    key = (task.name, method, seed)
                    run = work_dir / 'runs' / task.name / method / f'seed{seed}'
                    runs[key] = run
                    if _run_complete(run, task.iterations_of(method)):
                        judge(key, str(run / 'checkpoints' / 'latest.pt'),
                              run / 'pipeline_eval.json')
                        continue
                    urgency = jobs.FIRST if (task.name, method) == (deploy_task, 'logo') \
                        else jobs.TRAIN
                    jobs.add(urgency, ('train',) + key, _train_job, resolve(task.base),
                             run_overrides(task, method, seed, behavior, bags.get(task.name)),
                             str(run), task.iterations_of(method),
                             cost=task.cost_of(method))

        for task in preset.tasks:
            policy = behavior['npz'][task.name]
            judge((task.name, 'behavior', None), policy,
                  work_dir / 'behavior_eval' / f'{task.name}.json')
            jobs.add(jobs.URGENT, ('drive', task.name, 'behavior', None), drive_sequence,
                     policy, task.name, trajectory_waypoints(preset, task))
        queue_runs(with_bags=False, bags={})
        bag_tasks = [t for t in preset.tasks if any(needs_bags(t.name, m) for m in t.methods)]
        recording = _Background(lambda: {t.name: record_bags(t, behavior, work_dir)
                                         for t in bag_tasks}) if bag_tasks else None
        try:
            while jobs.busy() or recording is not None:
                for key, future in jobs.finished(timeout=0.5 if recording else None):
                    kind, rest = key[0], key[1:]
                    try:
                        result = future.result()
                    except Exception as exc:  # noqa: BLE001 - which job failed, one line
                        what = 'run' if kind == 'train' else kind
                        raise PipelineError(f'{what} {"/".join(map(str, rest))} failed: '
                                            f'{str(exc).splitlines()[0]}') from None
                    if kind == 'train':
                        trained += 1
                        LOG.info('trained %s (%.0f s since start)', '/'.join(map(str, rest)),
                                 time.monotonic() - t0)
                        run = Path(result)
                        judge(rest, str(run / 'checkpoints' / 'latest.pt'),
                              run / 'pipeline_eval.json')
                    elif kind == 'eval':
                        evals[rest] = result
                    else:
                        paths[drive.get(rest, rest[:2])] = result
                if recording is not None and recording.done():
                    bags = recording.get()
                    recording = None
                    queue_runs(with_bags=True, bags=bags)
                # After the bags: the two realtime ROS stages never share the CPUs.
                logo_runs = [k for k in runs if k[:2] == (deploy_task, 'logo')]
                if deployment is None and recording is None and logo_runs \
                        and all(k in evals for k in logo_runs):
                    # (Every LOGO run of the task is evaluated: one of them is shipped.)
                    policy = ship_logo(preset, runs, evals, out_dir, only=deploy_task)[
                        deploy_task]
                    LOG.info('deployment run (%s) beside the training', policy)
                    deployment = _Background(deployment_run, policy,
                                             preset.trajectory_waypoints,
                                             work_dir / 'deployment')
        except BaseException as exc:
            jobs.cancel()
            # A realtime ROS stage stops its nodes when it ends: let it end, so that no sim
            # or policy node outlives the pipeline (on Ctrl-C the nodes got the SIGINT too,
            # and the stage ends at once).
            for stage in (recording, deployment):
                if stage is not None:
                    stage.wait(None if isinstance(exc, Exception) else 30.0)
            raise
    LOG.info('evaluated %d policies (%.0f s since start)', len(evals), time.monotonic() - t0)
    # In the plan's order, not the order the jobs finished in (the report lists them so).
    order = [(t.name, 'behavior', None) for t in preset.tasks] + list(runs)
    evals = {k: evals[k] for k in order if k in evals}
    paths = {(t.name, m): paths[(t.name, m)] for t in preset.tasks
             for m in ('behavior', 'trpo', 'logo') if (t.name, m) in paths}
    shipped = ship_logo(preset, runs, evals, out_dir)
    # (The loop starts the deployment run whenever the preset has one to run.)
    deployment_result = deployment.get() if deployment is not None else None
    timing = {'wall_seconds': time.monotonic() - t0, 'cpu_seconds': _cpu_seconds() - cpu0,
              'workers': workers, 'runs_trained': trained, 'runs_total': len(runs)}
    history = read_json(work_dir / 'timings.json') or []
    history.append(dict(timing, finished=time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())))
    write_json(work_dir / 'timings.json', history)
    timing['history'] = history
    return report.write_report(preset, out_dir, runs, evals, paths, behavior, bags,
                               shipped, deployment_result, timing)


def ship_logo(preset: Preset, runs, evals, out_dir: Path,
              only: Optional[str] = None) -> Dict[str, str]:
    """Export each task's best-evaluated LOGO (pi_b) run to OUT/policies/TASK_logo.{npz,pt}.

    Each is stamped with the action selection its two evaluations favour (the policy node's
    ``action_selection: auto`` follows it). ``only``: that task alone.
    """
    shipped = {}
    for task in preset.tasks:
        if only is not None and task.name != only:
            continue
        cands = [(evals[k]['success_rate'], -k[2], run, k) for k, run in runs.items()
                 if k[0] == task.name and k[1] == 'logo' and k in evals]
        if not cands:
            continue
        _, _, best, key = max(cands, key=lambda c: (c[0], c[1]))
        selection = choose_action_selection(evals[key], evals[key]['sampled'])
        stem = out_dir / 'policies' / f'{task.name}_logo'
        stem.parent.mkdir(parents=True, exist_ok=True)
        source = best / 'checkpoints' / 'latest.pt'
        marker = stem.with_suffix('.source')
        stamp = f'{file_digest(source)} {selection}'
        if not (marker.is_file() and marker.read_text() == stamp
                and stem.with_suffix('.npz').is_file()):
            ship_policy(str(source), str(stem), task.name, action_selection=selection)
            marker.write_text(stamp)
        shipped[task.name] = str(stem) + '.npz'
    return shipped


def deployment_run(policy: str, waypoints, work: Path) -> Dict[str, Any]:
    """Realtime sim node + policy node (the LOGO policy) through ``waypoints``, recorded."""
    return deploy(policy, waypoints, work)


def _cpu_seconds() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def add_arguments(parser) -> None:
    """Arguments of ``logo pipeline``."""
    parser.add_argument('--preset', default='quick',
                        help='quick, paper, or a preset YAML (config/pipeline/)')
    parser.add_argument('--out', default='results', help='output directory (default results)')
    parser.add_argument('--work', '--storage', dest='work',
                        help='run directories, bags (default OUT/work); with --executor ray '
                        'on several machines, a path every node sees (a shared or network '
                        'directory)')
    parser.add_argument('--workers', type=int, help="parallel runs (default: the preset's; "
                        "with --executor ray, the cluster's CPUs)")
    parser.add_argument('--executor', choices=('local', 'ray'), default='local',
                        help='local: a pool of processes of this machine (default); ray: '
                        'one Ray task of 1 CPU per job (pip install -r '
                        'requirements-extras.txt)')
    parser.add_argument('--address', help='with --executor ray: the cluster to join '
                        '(HOST:PORT or auto; default: start one on this machine)')
    parser.add_argument('--seeds', help='run the preset on these seeds instead of its own: '
                        'a list or ranges, e.g. 100-104 or 0,1,5-9')


def run_cli(args) -> Dict[str, Any]:
    """Run ``logo pipeline`` from parsed arguments; return the summary."""
    preset = load_preset(args.preset)
    if getattr(args, 'seeds', None) is not None:
        preset = with_seeds(preset, parse_seeds(args.seeds))
    if args.address and args.executor != 'ray':
        raise PipelineError('--address needs --executor ray')
    summary = run_pipeline(preset, args.out, args.workers, args.work, args.executor,
                           args.address)
    return {'report': os.path.join(args.out, 'REPORT.md'),
            'summary': os.path.join(args.out, 'summary.json'),
            'wall_seconds': round(summary['timing']['wall_seconds'], 1),
            'cpu_seconds': round(summary['timing']['cpu_seconds'], 1)}


if __name__ == '__main__':
    import argparse
    p = argparse.ArgumentParser(prog='python -m logo_agent.experiments.pipeline')
    add_arguments(p)
    logging.basicConfig(level=logging.INFO, format='%(levelname)s %(name)s: %(message)s')
    print(json.dumps(run_cli(p.parse_args())))
    sys.exit(0)
