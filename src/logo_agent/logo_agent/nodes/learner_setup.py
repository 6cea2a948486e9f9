"""The learner node's configuration logic, free of ROS: which experiment, which backend.

``resolve_experiment`` turns the node's parameters into an ``ExperimentConfig`` and a run
directory:

- ``config``: an experiment YAML; '' = config/experiments/logo_waypoint.yaml (LOGO on the
  waypoint task, in-process PyBullet, guided by the shipped behavior policy);
- ``overrides``: ``key=value`` strings, as ``logo train --set``;
- ``backend``: '' keeps the config's env; ``inprocess`` maps a ROS env id to its PyBullet
  twin; ``ros`` maps a Kinematic/Bullet id to its ROS twin, with one rollout env per
  robot namespace (``namespaces``) and the evaluation env on the least busy robot;
- ``run_dir``: '' = runs/<name>-<UTC time>; a directory that already holds
  checkpoints/latest.pt is resumed.

A guidance checkpoint that is not found where the config says is looked up by file name in
the package's pretrained/ directory (installed trees do not keep the source layout).
"""
import dataclasses
import math
import os
import time
from typing import Any, Dict, List, Sequence, Tuple

from logo_agent.core.config import ConfigError, ExperimentConfig, from_dict, load_config, to_dict
from logo_agent.core.paths import config_dir, pretrained
from logo_agent.training.trainer import Trainer

BACKENDS = ('', 'inprocess', 'ros')
_ROS_TWIN = {'Kinematic': 'Ros', 'Bullet': 'Ros'}


@dataclasses.dataclass(frozen=True)
class LearnerSettings:
    """The learner node's parameters (config/learner.yaml)."""

    #: Experiment YAML ('' = config/experiments/logo_waypoint.yaml).
    config: str = ''
    #: ``key=value`` overrides of the experiment.
    overrides: Tuple[str, ...] = ()
    #: '' (as configured), 'inprocess' or 'ros'.
    backend: str = ''
    #: Robot namespaces for the ros backend (one rollout env each).
    namespaces: Tuple[str, ...] = ('',)
    #: 'lockstep' (our sim node) or 'realtime' (Gazebo, a real robot).
    ros_mode: str = 'lockstep'
    #: Seconds to wait for a robot's reply before counting it lost.
    ros_timeout: float = 10.0
    #: Seconds to wait for the first contact with each robot (DDS discovery, first odom and
    #: reset) before failing with a clear error: a robot may still be starting up.
    ros_connect_timeout: float = 30.0
    #: cmd_vel as geometry_msgs/TwistStamped (Jazzy's TurtleBot3, Gazebo, our sim node);
    #: false: Twist.
    ros_cmd_vel_stamped: bool = True
    #: Run directory ('' = runs/<name>-<time>); an existing run resumes.
    run_dir: str = ''
    #: Iterations (0 = the experiment's).
    iterations: int = 0

    def __post_init__(self) -> None:
        if self.backend not in BACKENDS:
            raise ValueError(f"parameter backend: expected '', 'inprocess' or 'ros', got "
                             f'{self.backend!r}')
        if self.ros_mode not in ('lockstep', 'realtime'):
            raise ValueError(f"parameter ros_mode: expected 'lockstep' or 'realtime', got "
                             f'{self.ros_mode!r}')
        if not self.namespaces:
            raise ValueError("parameter namespaces: give at least one (use [''] for the root)")
        if len(set(self.namespaces)) != len(self.namespaces):
            raise ValueError(f'parameter namespaces: duplicates in {list(self.namespaces)}')
        if self.iterations < 0:
            raise ValueError('parameter iterations: expected >= 0 (0 = the experiment value)')
        if not self.ros_timeout > 0:
            raise ValueError('parameter ros_timeout: expected a positive number of seconds')
        if not self.ros_connect_timeout > 0:
            raise ValueError('parameter ros_connect_timeout: expected a positive number of '
                             'seconds')


def default_config_path() -> str:
    return str(config_dir() / 'experiments' / 'logo_waypoint.yaml')


def _twin(env_id: str, backend: str) -> str:
    prefix, _, name = env_id.rpartition('/')
    if backend == 'ros':
        for src, dst in _ROS_TWIN.items():
            if name.startswith(src):
                return f'{prefix}/{dst}{name[len(src):]}'
        if name.startswith('Ros'):
            return env_id
    elif backend == 'inprocess' and name.startswith('Ros'):
        return f'{prefix}/Bullet{name[3:]}'
    elif backend == 'inprocess':
        return env_id
    raise ValueError(f'backend {backend}: env.id {env_id!r} is not a logo_agent robot env '
                     '(logo_agent/Kinematic*, Bullet* or Ros*)')


def resolve_experiment(settings: LearnerSettings) -> Tuple[Any, str, bool]:
    """Return (ExperimentConfig, run_dir, resume) for the node's settings."""
    path = settings.config or default_config_path()
    cfg = load_config(path, list(settings.overrides))
    data: Dict[str, Any] = to_dict(cfg)
    env = data['env']
    if settings.backend:
        env['id'] = _twin(env['id'], settings.backend)
        if env.get('eval_id'):
            env['eval_id'] = _twin(env['eval_id'], settings.backend)
    if env['id'].rpartition('/')[2].startswith('Ros'):
        ros = {'namespaces': list(settings.namespaces), 'mode': settings.ros_mode,
               'timeout': float(settings.ros_timeout),
               'connect_timeout': float(settings.ros_connect_timeout),
               'cmd_vel_stamped': bool(settings.ros_cmd_vel_stamped)}
        for key in ('kwargs', 'eval_kwargs'):
            kwargs = dict(env.get(key) or {})
            kwargs['backend_kwargs'] = dict(kwargs.get('backend_kwargs') or {}, **ros)
            env[key] = kwargs
        env['num_envs'] = len(settings.namespaces)
        if data['train']['batch_size'] < env['num_envs']:
            data['train']['batch_size'] = env['num_envs']
    if settings.iterations:
        data['train']['iterations'] = int(settings.iterations)
    checkpoint = data['guidance'].get('checkpoint')
    if checkpoint and not os.path.exists(checkpoint):
        shipped = pretrained(os.path.basename(checkpoint))
        if shipped.is_file():
            data['guidance']['checkpoint'] = str(shipped)
    try:
        cfg = from_dict(ExperimentConfig, data)
    except ConfigError as err:
        raise ConfigError(f'{err} (in {path})') from None
    run_dir = settings.run_dir or os.path.join(
        'runs', f"{cfg.name}-{time.strftime('%Y%m%d-%H%M%S', time.gmtime())}")
    resume = os.path.isfile(os.path.join(run_dir, 'checkpoints', 'latest.pt'))
    return cfg, os.path.abspath(run_dir), resume


def ensure_guidance(cfg: Any, run_dir: str, behavior_overrides: Sequence[str] = ()) -> Any:
    """Train the behavior policy first when the guidance checkpoint is missing.

    Applies to a missing ``guidance.checkpoint`` whose file name ends in ``_behavior.pt``
    (the shipped policy deleted, or a fresh install without it): TRPO on
    config/experiments/behavior_waypoint.yaml is run into ``<run_dir>/behavior`` and its
    latest checkpoint becomes the guidance. Returns the (possibly updated) config.
    """
    path = cfg.guidance.checkpoint
    if cfg.guidance.type != 'policy' or not path or os.path.exists(path):
        return cfg
    if not os.path.basename(path).endswith('_behavior.pt'):
        return cfg  # the trainer reports the missing file
    behavior_dir = os.path.join(run_dir, 'behavior')
    latest = os.path.join(behavior_dir, 'checkpoints', 'latest.pt')
    if not os.path.isfile(latest):
        behavior = load_config(str(config_dir() / 'experiments' / 'behavior_waypoint.yaml'),
                               ['train.progress=false', *behavior_overrides])
        trainer = Trainer(behavior, behavior_dir)
        try:
            trainer.run()
        finally:
            trainer.close()
    return dataclasses.replace(cfg, guidance=dataclasses.replace(cfg.guidance, checkpoint=latest))


def progress_values(row: Dict[str, Any]) -> List[Tuple[str, str]]:
    """Return an iteration's metrics row as (key, value) strings for a DiagnosticStatus."""
    out = []
    for key, value in row.items():
        if isinstance(value, float):
            out.append((key, f'{value:.6g}'))
        else:
            out.append((key, str(value)))
    return out


def iteration_line(row: Dict[str, Any], iterations: int) -> str:
    """One log line for an iteration's metrics row: where the run is and how it does."""
    def present(key: str) -> bool:
        value = row.get(key)
        return value is not None and not (isinstance(value, float) and math.isnan(value))

    def num(key: str, fmt: str = '{:.3g}') -> str:
        return fmt.format(row[key]) if present(key) else '-'

    parts = [f"iteration {int(row['iteration']) + 1}/{iterations}",
             f"{int(row.get('env_steps', 0))} steps", f"train return {num('train_return')}"]
    if present('train_success_rate'):  # robot tasks only
        parts.append(f"train success {num('train_success_rate', '{:.0%}')}")
    parts.append(f"eval return {num('eval_return')}")
    if present('eval_success_rate'):
        parts.append(f"eval success {num('eval_success_rate', '{:.0%}')}")
    parts.append(f"delta_k {num('delta_k')}")
    if present('policy_entropy'):
        parts.append(f"entropy {num('policy_entropy', '{:.2f}')}")
    parts.append(f"{num('wall_time', '{:.0f}')} s")
    return ', '.join(parts)
