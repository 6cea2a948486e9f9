"""The robot pipeline's plan, as pure data: presets, methods and each run's overrides.

A preset (``config/pipeline/NAME.yaml``) lists, per task, the base experiment, the methods
(``METHODS``), seeds, iteration budget and demonstration episodes. Nothing here trains,
records or evaluates: ``logo_agent.experiments.pipeline`` runs the stages.
"""
import dataclasses
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

from logo_agent.core.paths import config_dir
from turtlebot_sim.worlds import available_worlds
import yaml

DEMOS = ['guidance.type=demonstrations', 'guidance.path={bags}', 'guidance.checkpoint=null']
NO_GUIDANCE = ['guidance.type=none', 'guidance.checkpoint=null', 'guidance.projection=null']
# DAPG as its released code runs it (mjrl algos/dapg.py, hand_dapg dapg.txt), as the MuJoCo
# configs set it: step KL 0.025, damping 1e-4, BC for 5 epochs of minibatches of 32 (the
# weights 0.01 x 0.95^k are the algorithm's defaults).
DAPG = ['algorithm.name=dapg', 'algorithm.max_kl=0.025', 'algorithm.damping=1.0e-4',
        'algorithm.bc_epochs=5', 'algorithm.bc_batch_size=32']
# Overrides of each method over its task's base experiment (LOGO with the known pi_b).
# config/experiments/logo_{waypoint,obstacle}_demos.yaml carry what the logo_demos runs of
# the paper preset get, for `logo train` from a user's bags (a test holds them equal).
METHODS: Dict[str, Dict[str, List[str]]] = {
    'waypoint': {
        'logo': [],
        'logo_demos': DEMOS,
        'trpo': ['algorithm.name=trpo'] + NO_GUIDANCE,
        'bc_trpo': ['algorithm.name=bc_trpo'] + DEMOS,
        'dapg': DAPG + DEMOS,  # full state: waypoint only
        'gail': ['algorithm.name=gail'] + DEMOS,
        'pofd': ['algorithm.name=pofd'] + DEMOS,
        'expert_trpo': ['algorithm.name=trpo', 'env.kwargs.reward=dense'] + NO_GUIDANCE,
    },
    'obstacle': {
        'logo': [],
        # The discriminator needs guidance for longer than pi_b's K_delta of 5 before the
        # decay rule starts (experiments/logo_obstacle_demos.yaml says why).
        'logo_demos': DEMOS + ['guidance.k_delta=30'],
        'trpo': ['algorithm.name=trpo'] + NO_GUIDANCE,
        'gail': ['algorithm.name=gail'] + DEMOS,
        'pofd': ['algorithm.name=pofd'] + DEMOS,
    },
}
LABELS = {'behavior': 'behavior policy', 'logo': 'LOGO (pi_b)', 'logo_demos': 'LOGO (demos)',
          'trpo': 'TRPO (sparse)', 'bc_trpo': 'BC-TRPO', 'dapg': 'DAPG', 'gail': 'GAIL',
          'pofd': 'POfD',
          'expert_trpo': 'expert TRPO (dense)'}
ENV_IDS = {'waypoint': 'logo_agent/BulletWaypoint-v0', 'obstacle': 'logo_agent/BulletObstacle-v0'}
BEHAVIOR_NPZ = {'waypoint': 'waypoint_behavior.npz', 'obstacle': 'obstacle_behavior.npz'}


EVAL_METRICS = ('success_rate', 'collision_rate', 'time_to_goal', 'path_ratio')

# Relative cost of one training iteration, for running the longest runs first. Measured on
# an idle 2-core machine, two runs at a time (seconds per iteration of 2048 steps): the
# collection (waypoint 1.0, obstacle 1.35, with the lidar) plus the update (sparse TRPO 0.13,
# LOGO with pi_b 0.4-0.6, the discriminator methods 1.0 with B's 50 steps).
COLLECT_COST = {'waypoint': 1.0, 'obstacle': 1.35}
UPDATE_COST = {'trpo': 0.15, 'expert_trpo': 0.15, 'bc_trpo': 0.15, 'dapg': 0.3, 'logo': 0.5,
               'logo_demos': 1.0, 'gail': 1.0, 'pofd': 1.0}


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
    #: Methods with their own iteration budget (the others train ``iterations``).
    method_iterations: Dict[str, int] = dataclasses.field(default_factory=dict)
    demo_episodes: int = 10
    #: The turtlebot_sim world the demonstration bag is recorded in (None: the task's own).
    demo_world: Optional[str] = None
    #: The waypoint sequence of this task's trajectory plot (None: the preset's).
    trajectory_waypoints: Optional[Tuple[Tuple[float, float], ...]] = None

    def runs(self) -> List[Tuple[str, int]]:
        return [(m, s) for m in self.methods for s in self.method_seeds.get(m, self.seeds)]

    def iterations_of(self, method: str) -> int:
        """Return the iteration budget of ``method``'s runs."""
        return self.method_iterations.get(method, self.iterations)

    def cost_of(self, method: str) -> float:
        """Return the estimated cost of one of ``method``'s runs [s on an idle machine]."""
        return self.iterations_of(method) * (COLLECT_COST.get(self.name, 1.0)
                                             + UPDATE_COST.get(method, 1.0))


@dataclasses.dataclass(frozen=True)
class Preset:
    """A pipeline preset (config/pipeline/NAME.yaml)."""

    name: str
    tasks: Tuple[TaskPlan, ...]
    behavior_config: str
    eval_episodes: int = 30
    #: The behavior policy's evaluation episodes (None: eval_episodes). It is one policy, so
    #: its rates get a binomial interval over episodes, not a bootstrap over seeds: more
    #: episodes are what narrow it, at the cost of one evaluation per task.
    behavior_eval_episodes: Optional[int] = None
    eval_seed: int = 1000
    trajectory_waypoints: Tuple[Tuple[float, float], ...] = (
        (0.5, 1.0), (-0.3, 1.9), (0.6, 2.6))
    deployment: bool = True
    expected_minutes: Optional[float] = None
    workers: int = 2

    @property
    def behavior_episodes(self) -> int:
        """Return the behavior policy's evaluation episodes."""
        return self.behavior_eval_episodes or self.eval_episodes


def config_root() -> Path:
    """Return the directory holding experiments/, pipeline/ (logo_agent's config)."""
    return Path(config_dir())


def _waypoints(rows) -> Tuple[Tuple[float, float], ...]:
    out = tuple(tuple(float(v) for v in w) for w in rows)
    if not out or any(len(w) != 2 for w in out):
        raise ValueError('trajectory_waypoints: expected a list of [x, y] pairs')
    return out


def trajectory_waypoints(preset: 'Preset', task: TaskPlan) -> Tuple[Tuple[float, float], ...]:
    """Return the waypoint sequence of ``task``'s trajectory plot."""
    return task.trajectory_waypoints or preset.trajectory_waypoints


def _world(name: Optional[str], where: str) -> Optional[str]:
    if name is None:
        return None
    known = available_worlds()
    if str(name) not in known:
        raise PipelineError(f'{where}: unknown world {name!r} (known: {", ".join(known)})')
    return str(name)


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
            method_iterations = {str(k): int(v)
                                 for k, v in (t.get('method_iterations') or {}).items()}
            for key, value in method_iterations.items():
                if key not in methods or value < 1:
                    raise PipelineError(f'tasks.{tname}.method_iterations.{key}: expected a '
                                        f'method of tasks.{tname}.methods and a positive '
                                        f'number of iterations, got {value} {where}')
            tasks.append(TaskPlan(
                name=tname, base=str(t['base']), iterations=int(t['iterations']),
                methods=methods, seeds=seeds,
                method_seeds={k: tuple(int(s) for s in v)
                              for k, v in (t.get('method_seeds') or {}).items()},
                overrides=tuple(t.get('overrides') or ()),
                method_overrides={k: tuple(v) for k, v in (t.get('method_overrides')
                                                           or {}).items()},
                method_iterations=method_iterations,
                demo_episodes=int(t.get('demo_episodes', 10)),
                demo_world=_world(t.get('demo_world'), f'tasks.{tname}.demo_world {where}'),
                trajectory_waypoints=_waypoints(t['trajectory_waypoints'])
                if t.get('trajectory_waypoints') else None))
        ev = data.get('eval') or {}
        preset = Preset(
            name=str(data.get('name', path.stem)), tasks=tuple(tasks),
            behavior_config=str(data.get('behavior_config',
                                         'experiments/behavior_waypoint.yaml')),
            eval_episodes=int(ev.get('episodes', 30)), eval_seed=int(ev.get('seed', 1000)),
            behavior_eval_episodes=(int(ev['behavior_episodes'])
                                    if ev.get('behavior_episodes') is not None else None),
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


def parse_seeds(text: str) -> Tuple[int, ...]:
    """Return the seeds of ``text``: comma-separated seeds and ranges, e.g. ``0,1,5-9``.

    A range ``A-B`` holds A..B inclusive. One-line PipelineError on anything else (an empty
    item, a negative seed, a range that runs backwards, a seed given twice).
    """
    seeds: List[int] = []
    hint = 'expected comma-separated seeds or ranges such as 100-104 or 0,1,5-9'
    for item in str(text).split(','):
        item = item.strip()
        low, dash, high = item.partition('-')
        if not (low.strip().isdigit() and (not dash or high.strip().isdigit())):
            raise PipelineError(f'--seeds {text!r}: bad item {item!r} ({hint}; seeds are '
                                'integers >= 0)')
        first, last = int(low), int(high) if dash else int(low)
        if last < first:
            raise PipelineError(f'--seeds {text!r}: range {item!r} runs backwards ({hint})')
        seeds.extend(range(first, last + 1))
    twice = sorted({s for s in seeds if seeds.count(s) > 1})
    if twice:
        raise PipelineError(f'--seeds {text!r}: seed {twice[0]} given twice (each seed is '
                            'one run per method)')
    return tuple(seeds)


def with_seeds(preset: Preset, seeds: Sequence[int]) -> Preset:
    """Return ``preset`` run on ``seeds`` instead of its own.

    Every task's seed list becomes ``seeds``; a method with a seed list of its own
    (``method_seeds``, fewer seeds) takes as many of the new seeds as it had, from the front.
    """
    seeds = tuple(int(s) for s in seeds)
    if not seeds:
        raise PipelineError('--seeds: no seeds')
    tasks = tuple(dataclasses.replace(
        t, seeds=seeds, method_seeds={m: seeds[:len(own)] for m, own in t.method_seeds.items()})
        for t in preset.tasks)
    return dataclasses.replace(preset, tasks=tasks)


def resolve(rel: str) -> str:
    path = Path(rel)
    return str(path if path.is_absolute() else config_root() / path)


def needs_bags(task: str, method: str) -> bool:
    """Whether ``method`` on ``task`` learns from the demonstration bags."""
    return any('{bags}' in s for s in METHODS[task][method])


def run_overrides(task: TaskPlan, method: str, seed: int, behavior: Dict[str, Any],
                  bags: Optional[Path]) -> List[str]:
    """Return the ``key=value`` overrides of one run."""
    sets = [s.format(bags=Path(bags).resolve() if bags else None)
            for s in METHODS[task.name][method]]
    if method == 'logo':
        sets.append(f'guidance.checkpoint={behavior["checkpoint"]}')
    return [f'name={task.name}_{method}', f'train.seed={seed}',
            f'train.iterations={task.iterations_of(method)}', 'train.eval_every=1000000',
            # No evaluation worker and no value-fit threads: a run evaluates once, at its
            # end, and two runs already keep both cores busy (the fits' threads would only
            # contend with the other run: the same numbers, measured 8% slower updates).
            'train.eval_worker=false', 'algorithm.overlap_value_fits=false',
            # Each run's learning_curve.png is drawn once, at its end: the report draws the
            # curves, and redrawing every 20 s cost about 16 s of CPU over the quick preset.
            'train.plot_interval=null',
            *task.overrides, *sets, *task.method_overrides.get(method, ())]
