"""Gymnasium environments for the TurtleBot tasks, over any backend.

An environment is a task (:mod:`logo_agent.tasks`) plus a backend that turns a (v, omega)
command into the next pose and scan:

- ``kinematic``: turtlebot_sim's KinematicSim, the paper's low-fidelity equations (analytic
  lidar and footprint collisions for the obstacle task);
- ``bullet``: turtlebot_sim's BulletSim, PyBullet physics with a simulated LDS-01;
- ``ros``: topics of a real robot or a simulator (see :mod:`logo_agent.envs.ros`).

Registered ids (``register()``; kwargs of ``gymnasium.make`` override the defaults):

=====================================  =========  =========  =====  ==========
id                                     backend    task       obs    default reward
=====================================  =========  =========  =====  ==========
``logo_agent/KinematicWaypoint-v0``    kinematic  waypoint   3      sparse
``logo_agent/KinematicObstacle-v0``    kinematic  obstacle   9      sparse
``logo_agent/BulletWaypoint-v0``       bullet     waypoint   3      sparse
``logo_agent/BulletObstacle-v0``       bullet     obstacle   9      sparse
``logo_agent/RosWaypoint-v0``          ros        waypoint   3      sparse
``logo_agent/RosObstacle-v0``          ros        obstacle   9      sparse
``logo_agent/Waypoint-v0``             bullet     waypoint   3      sparse
``logo_agent/Obstacle-v0``             bullet     obstacle   9      sparse
=====================================  =========  =========  =====  ==========

``Waypoint-v0`` and ``Obstacle-v0`` are the tasks on the project's simulator (PyBullet), the
short names for other tools (rl-zoo3's ``--gym-packages logo_agent.envs``). The in-process
ids have a ``vector_entry_point`` (:mod:`logo_agent.envs.gym_vector`): ``gymnasium.make_vec``
steps the robots together, the PyBullet ones in one physics world.

Action space: ``Discrete(15)``, an index into the task's (v, omega) table. Observation: the
task's state (see :mod:`logo_agent.tasks.task`), float32. Reward: ``reward='sparse'`` (+1
reaching, -1 collision, else 0) or ``reward='dense'`` (the paper's shaped reward). Both are
always in ``info`` (``dense_reward``, ``sparse_reward``) with ``is_success``, ``collision``,
``out_of_bounds``, ``distance`` and ``waypoint``; ``reset`` gives the same keys (the task's
judgement of the start pose), so an episode's infos stack into arrays (Minari's
``DataCollector(record_infos=True)``). Start: the task's start pose (origin, heading +y);
the waypoint is drawn from the env's ``np_random`` in the frame of the pose the backend
reports after reset. Termination: reached, out of bounds, collision; truncation after
``episode_seconds`` (200 steps).

Arguments: ``task`` (a name or YAML path), ``backend``, ``reward``, ``task_overrides``
(a dict over the task config), ``backend_kwargs`` (passed to the simulator or ROS link),
``lidar_model`` (in-process sims: read each scan as a real driver publishes it, ``lds01``,
``lds02``, ``lds03``, ``ideal``, a list of them or ``random``, one drawn per episode; the
default None observes the sim's ideal array), ``render_mode`` (None or ``'rgb_array'``:
``render()`` returns a 256 x 256 top-down image of the arena, obstacles, the path driven this
episode, the waypoint and the robot, in the task frame; :mod:`logo_agent.envs.render`).
"""
import math
from typing import Any, Dict, Mapping, Optional, Tuple

import gymnasium
from gymnasium import spaces
from logo_agent.envs.backend import Backend, Reading, SimBackend
from logo_agent.envs.render import top_down_image
from logo_agent.envs.ros import RosBackend  # lazy: rclpy only for the ros backend
from logo_agent.tasks import load_task, RobotTask
from logo_agent.tasks.geometry import waypoint_in_start_frame
import numpy as np
from turtlebot_sim.lidar_models import LIDAR_MODELS
from turtlebot_sim.types import load_robot_config
from turtlebot_sim.worlds import load_world, place_world


ENV_IDS = {
    'logo_agent/KinematicWaypoint-v0': {'backend': 'kinematic', 'task': 'waypoint'},
    'logo_agent/KinematicObstacle-v0': {'backend': 'kinematic', 'task': 'obstacle'},
    'logo_agent/BulletWaypoint-v0': {'backend': 'bullet', 'task': 'waypoint'},
    'logo_agent/BulletObstacle-v0': {'backend': 'bullet', 'task': 'obstacle'},
    'logo_agent/RosWaypoint-v0': {'backend': 'ros', 'task': 'waypoint'},
    'logo_agent/RosObstacle-v0': {'backend': 'ros', 'task': 'obstacle'},
    'logo_agent/Waypoint-v0': {'backend': 'bullet', 'task': 'waypoint'},
    'logo_agent/Obstacle-v0': {'backend': 'bullet', 'task': 'obstacle'},
}
REWARDS = ('sparse', 'dense')


def lidar_model_names(lidar_model: Any) -> Tuple[str, ...]:
    """Names behind the envs' ``lidar_model`` argument (see :class:`SimBackend`).

    None or ``''``: none (the sim's ideal array); ``'random'``: every driver model; a name
    or a list of names: those.
    """
    if lidar_model in (None, ''):
        return ()
    if lidar_model == 'random':
        return tuple(LIDAR_MODELS)
    names = (lidar_model,) if isinstance(lidar_model, str) else tuple(lidar_model)
    if not names or not all(isinstance(name, str) for name in names):
        raise ValueError(f"lidar_model: expected a model name, a list of them or 'random', "
                         f'got {lidar_model!r}')
    return names


def make_backend(name: str, task: RobotTask, backend_kwargs: Mapping[str, Any],
                 lidar_model: Any = None) -> Backend:
    """Build a backend by name for a task (``lidar_model``: see :class:`SimBackend`)."""
    cfg = task.config
    kwargs = dict(backend_kwargs)
    lidar_models = lidar_model_names(lidar_model)
    if lidar_models and name == 'ros':
        raise ValueError('lidar_model: the ros backend reads the scans the robot or sim '
                         "publishes; set the sim node's lidar_model parameter instead")
    if name == 'kinematic':
        from turtlebot_sim.kinematic import KinematicSim  # lazy: see make_backend
        kwargs.setdefault('control_period', cfg.control_period)
        kwargs.setdefault('world', cfg.world)
        kwargs.setdefault('lidar', cfg.uses_lidar)
        return SimBackend(KinematicSim(num_robots=1, **kwargs), lidar_models)
    if name == 'bullet':
        from turtlebot_sim.bullet import BulletSim  # lazy: pybullet prints a banner on import
        kwargs.setdefault('world', cfg.world)
        kwargs.setdefault('control_period', cfg.control_period)
        kwargs.setdefault('lidar', cfg.uses_lidar)
        return SimBackend(BulletSim(**kwargs), lidar_models)
    if name == 'ros':
        kwargs.setdefault('control_period', cfg.control_period)
        kwargs.setdefault('need_scan', cfg.uses_lidar)
        return RosBackend(**kwargs)
    raise ValueError(f"backend: expected 'kinematic', 'bullet' or 'ros', got {name!r}")


class RobotEnv(gymnasium.Env):
    """A TurtleBot task over a backend (see the module docstring for the spec)."""

    metadata = {'render_modes': ['rgb_array'], 'render_fps': 10}

    def __init__(self, task: str = 'waypoint', backend: str = 'kinematic',
                 reward: str = 'sparse', task_overrides: Optional[Mapping[str, Any]] = None,
                 backend_kwargs: Optional[Mapping[str, Any]] = None,
                 render_mode: Optional[str] = None, backend_instance: Optional[Any] = None,
                 lidar_model: Any = None) -> None:
        if reward not in REWARDS:
            raise ValueError(f'reward: expected one of {REWARDS}, got {reward!r}')
        if render_mode not in (None, 'rgb_array'):
            raise ValueError(f"render_mode: expected None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.task = load_task(task, task_overrides)
        self.reward_type = reward
        self.backend_name = backend
        cfg = self.task.config
        self.action_table = cfg.action_table.astype(np.float64)
        self.action_space = spaces.Discrete(len(self.action_table))
        reach = (cfg.boundary + max(abs(v) for v in cfg.waypoint_x_range)
                 + abs(cfg.waypoint_y) + 1.0) / cfg.boundary
        low = [-reach, -reach, -math.pi] + [0.0] * cfg.lidar_sectors
        high = [reach, reach, math.pi] + [cfg.lidar_range_max] * cfg.lidar_sectors
        self.observation_space = spaces.Box(np.array(low, np.float32),
                                            np.array(high, np.float32), dtype=np.float32)
        self.backend = (backend_instance if backend_instance is not None
                        else make_backend(backend, self.task, backend_kwargs or {},
                                          lidar_model))
        self._start = np.asarray(cfg.start_pose, dtype=np.float64)
        self._waypoint = np.zeros(2)
        self._steps = 0
        self._closed = False
        self._path = [np.asarray(cfg.start_pose, dtype=np.float64)]
        self._obstacles = None

    @property
    def observation_names(self) -> list:
        """Names of the observation dims (recorded in checkpoints by the trainer)."""
        return self.task.config.observation_names

    # The waypoint in the odom frame (for logging and the ROS goal).
    @property
    def waypoint_odom(self) -> np.ndarray:
        nominal = self.task.config.start_pose
        offset = (self._waypoint[0] - nominal[0], self._waypoint[1] - nominal[1])
        return np.array(waypoint_in_start_frame(tuple(self._start), offset, nominal[2]))

    def _observe(self, reading: Reading, pose: Optional[np.ndarray] = None) -> np.ndarray:
        """Return the observation of a reading (``pose``: its task-frame pose, when known)."""
        if pose is None:
            pose = self.task.to_task_frame(reading.pose, self._start)
        scan = reading.scan
        if self.task.config.uses_lidar and scan is None:
            raise RuntimeError(f'backend {self.backend_name!r} gave no scan: task '
                               f'{self.task.config.name!r} needs the lidar')
        obs = self.task.observe(pose, self._waypoint, scan)
        # A lidar sector with no valid beam saw nothing: read it as the maximum range.
        nan = np.isnan(obs)
        if nan.any():
            obs = np.where(nan, np.float32(self.task.config.lidar_range_max), obs)
        # (+-inf clip to the bounds.)
        return np.minimum(np.maximum(obs, self.observation_space.low),
                          self.observation_space.high)

    def reset(self, *, seed: Optional[int] = None,
              options: Optional[Dict[str, Any]] = None) -> Tuple[np.ndarray, Dict[str, Any]]:
        super().reset(seed=seed)
        backend_seed = int(self.np_random.integers(2 ** 31 - 1))
        reading = self.backend.reset(tuple(self.task.config.start_pose), backend_seed)
        self._start = np.asarray(reading.pose, dtype=np.float64)
        if options and 'waypoint' in options:
            self._waypoint = np.asarray(options['waypoint'], dtype=np.float64).reshape(2)
        else:
            self._waypoint = self.task.sample_waypoint(self.np_random)
        self._steps = 0
        pose = self.task.to_task_frame(reading.pose, self._start)
        self._path = [np.asarray(pose, dtype=np.float64)]
        obs = self._observe(reading, pose)
        # The keys of every step's info, with the start's values: recorders that keep infos
        # per step (Minari's DataCollector) need one structure for the whole episode.
        outcome = self.task.evaluate(pose, self._waypoint, 0, False)
        return obs, self._info(outcome, pose, False)

    def step(self, action: Any) -> Tuple[np.ndarray, float, bool, bool, Dict[str, Any]]:
        self.send_action(action)
        return self.finish_step()

    def send_action(self, action: Any) -> None:
        """First half of ``step``: hand the action's command to the backend."""
        index = int(action)
        if not 0 <= index < len(self.action_table):
            raise ValueError(f'action {action!r} outside Discrete({len(self.action_table)})')
        self.backend.send(self.action_table[index])

    def finish_step(self) -> Tuple[np.ndarray, float, bool, bool, Dict[str, Any]]:
        """Second half of ``step``: wait for the backend's reading and judge it."""
        reading = self.backend.receive()
        self._steps += 1
        pose = self.task.to_task_frame(reading.pose, self._start)
        self._path.append(np.asarray(pose, dtype=np.float64))
        collided = reading.collision
        if collided is None:
            collided = self.task.collision_from_scan(reading.scan)
        outcome = self.task.evaluate(pose, self._waypoint, self._steps, collided)
        reward = outcome.dense_reward if self.reward_type == 'dense' else outcome.sparse_reward
        truncated = outcome.truncated
        if reading.interrupted:  # the robot was reset under us: this episode is over
            reward, truncated = 0.0, not outcome.terminated
        return (self._observe(reading, pose), float(reward), outcome.terminated, truncated,
                self._info(outcome, pose, reading.interrupted))

    def _info(self, outcome: Any, pose: np.ndarray, interrupted: bool) -> Dict[str, Any]:
        """Return the info of reset and step (the same keys; see the module docstring)."""
        return {
            'is_success': outcome.reached, 'collision': outcome.collided,
            'out_of_bounds': outcome.out_of_bounds, 'distance': outcome.distance,
            'heading_error': outcome.heading_error, 'dense_reward': outcome.dense_reward,
            'sparse_reward': outcome.sparse_reward, 'waypoint': self._waypoint.copy(),
            'waypoint_odom': self.waypoint_odom, 'pose': np.asarray(pose, dtype=np.float64),
            'steps': self._steps, 'interrupted': bool(interrupted),
        }

    def render(self) -> Optional[np.ndarray]:
        """Return the top-down ``rgb_array`` image (see the module docstring), or None."""
        if self.render_mode is None:
            return None
        cfg = self.task.config
        if self._obstacles is None:  # the world as the task frame sees it
            world = load_world(cfg.world) if self.backend_name != 'ros' else None
            self._obstacles = () if world is None else place_world(
                world, tuple(cfg.start_pose)).obstacles
        path = np.asarray(self._path)
        return top_down_image(cfg.boundary, self._obstacles, path[:, :2],
                              tuple(self._waypoint), cfg.goal_tolerance, tuple(path[-1]),
                              load_robot_config().footprint_radius)

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self.backend.close()


def register() -> None:
    """Register the robot envs with Gymnasium (idempotent)."""
    for env_id, kwargs in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            vector = ('logo_agent.envs.gym_vector:robot_vector' if kwargs['backend'] != 'ros'
                      else None)
            gymnasium.register(id=env_id, entry_point='logo_agent.envs.robot:RobotEnv',
                               vector_entry_point=vector, kwargs=dict(kwargs))
