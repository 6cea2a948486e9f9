"""The backend interface of the robot envs, and the in-process backend over turtlebot_sim.

A backend is one robot driven by (v, omega) commands: a simulator in this process
(:class:`SimBackend`) or topics of a robot or simulator over ROS
(:class:`logo_agent.envs.ros.RosBackend`). It knows nothing of tasks or rewards.
"""
import dataclasses
from typing import Any, Optional, Protocol, Sequence, Tuple

from logo_agent.tasks.geometry import Scan
import numpy as np
from turtlebot_sim.lidar_models import LIDAR_MODELS, LidarModel


@dataclasses.dataclass(frozen=True)
class Reading:
    """What a backend reports after a reset or a step, for one robot."""

    pose: np.ndarray                 # (3,) x, y, yaw in the odom frame
    scan: Optional[Any]              # (360,) ranges, a tasks.geometry.Scan, or None
    collision: Optional[bool]        # None: the backend cannot sense contact
    time: float = 0.0                # backend time [s]
    interrupted: bool = False        # someone else reset this robot since our reset


class Backend(Protocol):
    """One robot driven by (v, omega) commands.

    ``step`` is ``send`` then ``receive``; a vector env sends to every robot first and then
    waits for all, so robots in other processes advance in parallel.
    """

    def reset(self, pose: Tuple[float, float, float], seed: Optional[int]) -> Reading: ...

    def send(self, command: np.ndarray) -> None: ...

    def receive(self) -> Reading: ...

    def close(self) -> None: ...


class SimBackend:
    """One robot of a turtlebot_sim simulator (KinematicSim or BulletSim).

    ``lidar_models``: the drivers whose LaserScan the scan is read as
    (:mod:`turtlebot_sim.lidar_models`: ``ideal``, ``lds01``, ``lds02``, ``lds03``). Empty: the
    simulator's ideal 360-beam array as is. One name: every scan through that driver's
    conventions (LDS-01 zeros, LDS-02 NaN bins and varying beam counts). Several: each episode
    draws one, from the reset's seed, so a policy is trained on what every driver publishes.
    Collisions stay the simulator's own.
    """

    def __init__(self, sim: Any, lidar_models: Sequence[str] = ()) -> None:
        self.sim = sim
        self._command = np.zeros((1, 2))
        self._lockstep: Optional[Tuple['Lockstep', int]] = None
        self.lidar_models = tuple(lidar_models)
        self._lidar = None
        if self.lidar_models:
            unknown = [name for name in self.lidar_models if name not in LIDAR_MODELS]
            if unknown:
                raise ValueError(f'lidar_model: expected names from {LIDAR_MODELS}, got '
                                 f'{unknown[0]!r}')

    def _reading(self, state: Any) -> Reading:
        scan = None if state.scan is None else np.asarray(state.scan[0], dtype=np.float64)
        if scan is not None and self._lidar is not None:
            fields = self._lidar.convert(scan)
            scan = Scan(fields.ranges.astype(np.float64), fields.angle_min,
                        fields.angle_increment, fields.range_min, fields.range_max)
        return Reading(pose=np.asarray(state.pose[0], dtype=np.float64), scan=scan,
                       collision=bool(state.collision[0]), time=float(state.time))

    def reset(self, pose: Tuple[float, float, float], seed: Optional[int]) -> Reading:
        if self.lidar_models:
            rng = np.random.default_rng(seed)
            name = self.lidar_models[int(rng.integers(len(self.lidar_models)))]
            lidar = self.sim.robot.lidar
            self._lidar = LidarModel(name, lidar.range_min, lidar.range_max,
                                     seed=int(rng.integers(2 ** 31 - 1)))
        return self._reading(self.sim.reset(poses=np.asarray([pose], dtype=np.float64),
                                            seed=seed))

    def send(self, command: np.ndarray) -> None:
        self._command = np.asarray(command, dtype=np.float64).reshape(1, 2)
        if self._lockstep is not None:
            self._lockstep[0].send(self._lockstep[1], self._command)

    def receive(self) -> Reading:
        if self._lockstep is not None:
            return self._reading(self._lockstep[0].receive(self._lockstep[1]))
        return self._reading(self.sim.step(self._command))

    def join(self, lockstep: 'Lockstep', index: int) -> None:
        """Step from now on as robot ``index`` of ``lockstep`` (robots of one world)."""
        self._lockstep = (lockstep, index)

    def close(self) -> None:
        self.sim.close()


class Lockstep:
    """The robots of one shared PyBullet world, stepped together (``BulletSim.step_together``).

    A physics step moves every robot of a world, so a step is a round: every robot sends its
    command, then each receives its state. The first receive of a round steps them all; a
    receive before every robot has sent, or a second one in the same round, raises instead
    of moving a robot on another's schedule.
    """

    def __init__(self, sims: Sequence[Any]) -> None:
        self.sims = list(sims)
        self._commands: list = [None] * len(self.sims)
        self._states: Optional[list] = None
        self._unread: set = set()

    def send(self, index: int, command: np.ndarray) -> None:
        if self._unread:
            raise RuntimeError(f'robot {index} sent a command while robots '
                               f'{sorted(self._unread)} of its shared world had not received '
                               'the last step: they step together')
        self._commands[index] = command

    def receive(self, index: int) -> Any:
        if self._states is None or index not in self._unread:
            missing = [i for i, c in enumerate(self._commands) if c is None]
            if missing:
                raise RuntimeError(f'robot {index} waits for a step, but robots {missing} of '
                                   'its shared world sent no command: they step together')
            self._states = type(self.sims[0]).step_together(self.sims, self._commands)
            self._commands = [None] * len(self.sims)
            self._unread = set(range(len(self.sims)))
        self._unread.discard(index)
        return self._states[index]
