"""PyBullet physics world with one TurtleBot3 Burger: diff drive, LDS-01 lidar, collisions."""
import contextlib
import ctypes
import logging
import math
import os
from pathlib import Path
import sys
import tempfile
from typing import Any, Iterator, List, Optional, Sequence, Tuple, Union

import numpy as np
import pybullet

from turtlebot_sim import raycast
from turtlebot_sim.description import physics_urdf, robot_description, URDF_PATH
from turtlebot_sim.lidar_models import LidarModel, ScanFields
from turtlebot_sim.types import (
    as_poses, load_robot_config, RobotConfig, sanitize_commands, SimState, wrap_angle)
from turtlebot_sim.worlds import load_world, ObstacleField, place_world, World

LOGGER = logging.getLogger(__name__)

__all__ = ['BulletSim', 'DEFAULT_PHYSICS_TIMESTEP', 'URDF_PATH']

#: Default physics step [s]. 1/60 s (6 substeps per 0.1 s control period) drives, turns,
#: collides and presses against obstacles as 1/240 s does (within 2 mm, tested) at half the
#: cost of 1/120 s (README, "Physics step").
DEFAULT_PHYSICS_TIMESTEP = 1.0 / 60.0

_WHEEL_JOINTS = ('wheel_left_joint', 'wheel_right_joint')
_CASTER_LINK = 'caster_back_link'
#: Farthest point of the robot's collision shapes from base_link's z axis [m] (base box corner
#: at (-0.102, +-0.07)), plus a margin; beyond this plus one period's travel from every obstacle
#: the per-physics-step contact query is skipped.
_ROBOT_REACH = 0.13 + 0.02

#: Collision filter of the robot's links: the group the URDF loader gives a movable body's
#: links (btBroadphaseProxy::DefaultFilter), and every group but that one, so a robot meets the
#: floor and the obstacles (StaticFilter) and never another robot of a shared world (its own
#: links never collide with each other anyway: no self-collision). Re-applied on reset to drop
#: cached contacts.
_ROBOT_FILTER_GROUP = 1
_ROBOT_FILTER_MASK = -1 ^ 1
#: What two sims must agree on to share one PyBullet world (``physics_host``).
_SHARED_SETTINGS = ('control_period', 'physics_timestep', 'solver', 'solver_iterations',
                    'start_pose')

_SOLVERS = {'dantzig': pybullet.CONSTRAINT_SOLVER_LCP_DANTZIG,
            'pgs': pybullet.CONSTRAINT_SOLVER_LCP_SI}


@contextlib.contextmanager
def _quiet_c_stdout() -> Iterator[None]:
    """Silence C-level writes to fd 1 (PyBullet prints a banner when the solver changes)."""
    try:
        sys.stdout.flush()
        libc = ctypes.CDLL(None)
        saved = os.dup(1)
    except (OSError, ValueError, AttributeError):
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        libc.fflush(None)
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


class BulletSim:
    """A TurtleBot3 Burger on a flat floor with static boxes and cylinders, in PyBullet.

    One owned PyBullet client per instance (DIRECT, or GUI with ``gui=True``), every call
    passes its ``physicsClientId``; ``close()`` disconnects.

    Action space: ``commands`` (1, 2) float = (v [m/s], omega [rad/s]) in base_footprint,
    clamped to |v| <= 0.22 m/s and |omega| <= 2.84 rad/s (robot config); a NaN/inf stops the
    robot. The command is ramped at most ``max_linear_acceleration`` (2 m/s^2) and
    ``max_angular_acceleration`` (12 rad/s^2) per physics step and turned into wheel speeds
    w_l,r = (v -+ omega * separation / 2) / radius, scaled down together if one exceeds
    ``max_wheel_velocity`` (6.9 rad/s: v and omega cannot both be at their limits, as on the
    real robot), held by velocity motors limited to ``max_wheel_torque`` (1.4 N m). The robot
    moves by wheel-ground friction (wheels mu = 1, caster frictionless), so it can slip, push,
    get stuck and tip like a real one.

    Observation (:class:`~turtlebot_sim.types.SimState`, N = 1):
        pose: (1, 3) x, y [m], yaw [rad] of base_footprint in the odom frame. The odom frame is
            the world frame (Gazebo's ``odometry_source: world``): ground truth, no drift.
        twist: (1, 2) measured forward speed v [m/s] of base_footprint and yaw rate omega
            [rad/s], averaged over the control period (as wheel odometry measures them); zero
            after reset.
        scan: (1, 360) LDS-01 ranges [m] when ``lidar=True``: beam i at i degrees CCW from
            base_scan +x, base_scan at (-0.032, 0, 0.172) m in base_link (0.010 m above
            base_footprint); rays from range_min (0.12 m) to range_max (3.5 m) against the
            obstacles (as ``rayTestBatch`` casts them, computed in closed form: ``_scan``);
            ``inf`` where nothing is hit (REP-117); Gaussian noise of
            ``lidar_noise_std`` [m] on hits, clipped to [range_min, range_max]. None without
            lidar.
        collision: (1,) bool, a contact point between the robot and any obstacle at any physics
            step of the control period.
        time: simulated seconds since reset.

    Timing: each ``step`` runs round(control_period / physics_timestep) physics steps (6 at
    the defaults 0.1 s and 1/60 s); the sensors are read after the last one.

    Starting state: ``reset()`` places the robot at rest at ``poses`` or the start pose
    (``start_pose``, else the world's, default (0, 0, pi/2): origin heading +y) in the world
    built once by the constructor. A world's obstacles are described relative to the world's
    own start pose: with another ``start_pose`` they are moved with it (rigidly, see
    :func:`turtlebot_sim.worlds.place_world`), so the robot sees the same scene from its start;
    ``reset(poses=...)`` moves only the robot. On reset, base pose and velocity, wheel angles
    and speeds, motor targets and the command ramp are reset, and the robot's cached contacts
    are dropped, so the state after a reset, and the run that follows, are bit-identical to
    those of a freshly built world (tested). The world is not rebuilt: with PyBullet 3.2.7 each
    rebuild leaked ~20 KiB (a Dantzig solver that has stepped is never freed when replaced;
    README, "Memory").

    Shared worlds: ``physics_host=other`` puts this robot into ``other``'s PyBullet world
    (its floor and obstacles, which must be the same world) instead of a world of its own.
    The robots pass through each other, and a physics step moves them all, so they step
    together, with :meth:`step_together`; each moves, collides and scans exactly as it would
    alone (bit for bit, tested), at about 20% less physics per robot. ``step`` is for a
    robot alone in its world.

    Determinism: the physics is deterministic (no contact history across resets,
    deterministic overlapping pairs) and so are the closed-form ray casts; the lidar noise
    comes from a numpy Generator seeded by ``seed`` and by ``reset(seed=...)``. Same seed,
    same commands: same trajectory and scans.

    Args:
        world: a world name in config/worlds/ (``empty``, ``obstacle``, ``cluttered``), a YAML
            path or a World.
        control_period: seconds per ``step``.
        lidar: simulate the LDS-01.
        lidar_noise_std: range noise [m] (0 = exact).
        seed: seed of the lidar noise (reset(seed=...) reseeds).
        gui: open the PyBullet GUI instead of DIRECT.
        robot: robot name in config/robot/, a YAML path or a RobotConfig.
        physics_timestep: PyBullet fixed time step [s].
        solver_iterations: constraint solver iterations per physics step (PGS, and Dantzig's
            fallback).
        solver: ``dantzig`` (MLCP, default: exact drive and turn distances, fastest for this
            small contact set) or ``pgs`` (PyBullet's default projected Gauss-Seidel).
        start_pose: default reset pose (x, y, yaw); the world's obstacles follow it.
        lidar_model: the driver whose LaserScan :meth:`laser_scan` reproduces (``ideal``,
            ``lds01``, ``lds02``, ``lds03``; :mod:`turtlebot_sim.lidar_models`).
            ``state.scan`` stays the ideal 360-beam scan whatever the model.
        lidar_model_seed: seed of the lidar model's own generator (it never touches the
            physics or the noise stream).
        physics_host: another BulletSim whose PyBullet world this robot joins (see "Shared
            worlds"); None: a world of its own.
    """

    num_robots = 1

    def __init__(self, world: Union[str, World] = 'empty', control_period: float = 0.1,
                 lidar: bool = True, lidar_noise_std: float = 0.01, seed: Optional[int] = 0,
                 gui: bool = False, robot: Union[str, RobotConfig] = 'burger',
                 physics_timestep: float = DEFAULT_PHYSICS_TIMESTEP,
                 solver_iterations: int = 50, start_pose: Optional[Any] = None,
                 solver: str = 'dantzig', lidar_model: str = 'ideal',
                 lidar_model_seed: Optional[int] = 0,
                 physics_host: Optional['BulletSim'] = None) -> None:
        for name, value in (('control_period', control_period),
                            ('physics_timestep', physics_timestep)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError('%s must be a positive number of seconds, got %r'
                                 % (name, value))
        if not (math.isfinite(lidar_noise_std) and lidar_noise_std >= 0):
            raise ValueError('lidar_noise_std must be >= 0 m, got %r' % (lidar_noise_std,))
        if not isinstance(solver_iterations, int) or solver_iterations < 1:
            raise ValueError('solver_iterations must be a positive integer, got %r'
                             % (solver_iterations,))
        if solver not in _SOLVERS:
            raise ValueError('solver must be one of %s, got %r' % (', '.join(_SOLVERS), solver))
        self.solver = solver
        world = world if isinstance(world, World) else load_world(world)
        self.start_pose = tuple(world.start_pose if start_pose is None else start_pose)
        self.world = place_world(world, self.start_pose)
        self.robot = robot if isinstance(robot, RobotConfig) else load_robot_config(robot)
        self.lidar_model = LidarModel(lidar_model, self.robot.lidar.range_min,
                                      self.robot.lidar.range_max, seed=lidar_model_seed)
        self.control_period = float(control_period)
        self.physics_timestep = float(physics_timestep)
        self.substeps = max(1, int(round(self.control_period / self.physics_timestep)))
        if abs(self.substeps * self.physics_timestep - self.control_period) > 1e-9:
            LOGGER.warning('control_period %.6g s is not a multiple of physics_timestep %.6g s: '
                           'each step simulates %d physics steps = %.6g s', control_period,
                           physics_timestep, self.substeps, self.substeps * physics_timestep)
        self.solver_iterations = solver_iterations
        self.lidar = bool(lidar)
        self.lidar_noise_std = float(lidar_noise_std)
        self._seed = seed
        self._rng = np.random.default_rng(seed)
        self._limits = self.robot.command_limits
        self._limit_v, self._limit_w = (float(v) for v in self._limits)
        robot = self.robot
        # (half the wheel separation, wheel radius, top wheel speed), the motors' torques.
        self._wheel_geometry = (robot.wheel_separation / 2.0, robot.wheel_radius,
                                robot.max_wheel_velocity)
        self._wheel_forces = [robot.max_wheel_torque] * 2
        # The command ramp: the largest change of (v, omega) per physics step.
        self._max_ramp = (robot.max_linear_acceleration * self.physics_timestep,
                          robot.max_angular_acceleration * self.physics_timestep)
        lidar_cfg = self.robot.lidar
        angles = lidar_cfg.angles
        self._beam_dirs = np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)], 1)
        self._scan_offset = np.asarray(self.robot.base_scan_offset)
        self._no_noise = np.zeros(0)
        self._footprint_z = self.robot.base_footprint_to_base_link_z
        self._robot_id = -1
        self._obstacle_ids: List[int] = []
        self._state: Optional[SimState] = None
        self._time = 0.0
        if physics_host is None:
            self._client = pybullet.connect(pybullet.GUI if gui else pybullet.DIRECT)
            if self._client < 0:
                raise RuntimeError('cannot connect to PyBullet (%s)'
                                   % ('GUI' if gui else 'DIRECT'))
            #: The sims of this PyBullet world, in the order their robots were loaded.
            self._members: List['BulletSim'] = [self]
            self._build()
        else:
            self._join(physics_host, gui)
        self._load_robot()
        self._place(as_poses(None, 1, self.start_pose)[0])
        self._state = self._observe(collision=False)

    # -- construction -----------------------------------------------------------------------
    def _join(self, host: 'BulletSim', gui: bool) -> None:
        """Share ``host``'s PyBullet world: its client, floor and obstacles."""
        if not isinstance(host, BulletSim) or host._client < 0:
            raise ValueError('physics_host must be an open BulletSim, got %r' % (host,))
        if gui:
            raise ValueError("gui: a robot that joins another sim's world uses its client; "
                             'open the GUI on the host')
        for name in _SHARED_SETTINGS:
            if getattr(self, name) != getattr(host, name):
                raise ValueError('physics_host: %s differs (%r here, %r on the host): only '
                                 'sims with the same settings share a world'
                                 % (name, getattr(self, name), getattr(host, name)))
        if self.world.obstacles != host.world.obstacles:
            raise ValueError('physics_host: the host has other obstacles; only sims of the '
                             'same world share one')
        self._client = host._client
        self._members = host._members
        self._members.append(self)
        self._plane_id = host._plane_id
        self._obstacle_ids = host._obstacle_ids
        self._obstacle_set = host._obstacle_set
        self._field = host._field

    def _build(self) -> None:
        """Create the world: floor and obstacles (once, by the constructor of its host)."""
        cid = self._client
        pybullet.setGravity(0, 0, -9.81, physicsClientId=cid)
        pybullet.setPhysicsEngineParameter(
            fixedTimeStep=self.physics_timestep, numSolverIterations=self.solver_iterations,
            deterministicOverlappingPairs=1, physicsClientId=cid)
        if self.solver == 'dantzig':
            # Once per client: a Dantzig solver that has stepped leaks when it is replaced (by
            # another switch, or by resetSimulation, which restores PGS): reset in place.
            with _quiet_c_stdout():
                pybullet.setPhysicsEngineParameter(
                    constraintSolverType=_SOLVERS['dantzig'], globalCFM=1e-6,
                    physicsClientId=cid)
        plane = pybullet.createCollisionShape(pybullet.GEOM_PLANE, physicsClientId=cid)
        self._plane_id = pybullet.createMultiBody(0, plane, physicsClientId=cid)
        pybullet.changeDynamics(self._plane_id, -1, lateralFriction=1.0, physicsClientId=cid)
        self._obstacle_ids = []
        for obstacle in self.world.obstacles:
            if obstacle.kind == 'cylinder':
                shape = pybullet.createCollisionShape(
                    pybullet.GEOM_CYLINDER, radius=obstacle.radius, height=obstacle.height,
                    physicsClientId=cid)
            else:
                shape = pybullet.createCollisionShape(
                    pybullet.GEOM_BOX, halfExtents=[s / 2.0 for s in obstacle.size],
                    physicsClientId=cid)
            body = pybullet.createMultiBody(
                0, shape, basePosition=[obstacle.position[0], obstacle.position[1],
                                        obstacle.height / 2.0],
                baseOrientation=pybullet.getQuaternionFromEuler([0, 0, obstacle.yaw]),
                physicsClientId=cid)
            self._obstacle_ids.append(body)
        self._obstacle_set = frozenset(self._obstacle_ids)
        self._field = ObstacleField(self.world.obstacles)

    def _load_robot(self) -> None:
        """Load the robot into the world and set its friction and collision filter."""
        cid = self._client
        x, y, yaw = self.start_pose
        with tempfile.TemporaryDirectory(prefix='turtlebot_sim_') as folder:
            # PyBullet loads files only: the physics subset of the URDF, read once here.
            path = Path(folder) / 'burger_physics.urdf'
            path.write_text(physics_urdf(robot_description(URDF_PATH)), encoding='utf-8')
            self._robot_id = pybullet.loadURDF(
                str(path), [x, y, self._footprint_z],
                pybullet.getQuaternionFromEuler([0, 0, yaw]),
                flags=pybullet.URDF_USE_INERTIA_FROM_FILE | pybullet.URDF_USE_IMPLICIT_CYLINDER,
                physicsClientId=cid)
        names = {}
        for j in range(pybullet.getNumJoints(self._robot_id, physicsClientId=cid)):
            info = pybullet.getJointInfo(self._robot_id, j, physicsClientId=cid)
            names[info[1].decode()] = j
            names[info[12].decode()] = j
        self._wheels = [names[n] for n in _WHEEL_JOINTS]
        # (Damping arguments apply to the base only: passing them for a link drops the call.)
        pybullet.changeDynamics(self._robot_id, -1, linearDamping=0.0, angularDamping=0.0,
                                physicsClientId=cid)
        for link in [-1] + list(range(len(names) // 2)):
            pybullet.changeDynamics(self._robot_id, link, lateralFriction=1.0,
                                    spinningFriction=0.0, rollingFriction=0.0,
                                    physicsClientId=cid)
        pybullet.changeDynamics(self._robot_id, names[_CASTER_LINK], lateralFriction=0.0,
                                physicsClientId=cid)
        self._robot_links = [-1] + list(range(len(names) // 2))
        # Centre of mass of base_link in its frame: PyBullet poses the base by its COM.
        self._com_offset = np.asarray(
            pybullet.getDynamicsInfo(self._robot_id, -1, physicsClientId=cid)[3])

    def _place(self, pose: np.ndarray) -> None:
        """Put the robot at rest at pose (x, y, yaw) of base_footprint."""
        cid = self._client
        x, y, yaw = (float(v) for v in pose)
        quat = pybullet.getQuaternionFromEuler([0, 0, yaw])
        c, s = math.cos(yaw), math.sin(yaw)
        ox, oy, oz = self._com_offset
        com = [x + c * ox - s * oy, y + s * ox + c * oy, self._footprint_z + oz]
        pybullet.resetBasePositionAndOrientation(self._robot_id, com, quat,
                                                 physicsClientId=cid)
        pybullet.resetBaseVelocity(self._robot_id, [0, 0, 0], [0, 0, 0], physicsClientId=cid)
        for j in self._wheels:
            pybullet.resetJointState(self._robot_id, j, 0.0, 0.0, physicsClientId=cid)
        self._target = (0.0, 0.0)
        self._apply_wheels(self._target)
        self._forget_contacts()
        self._time = 0.0

    def _forget_contacts(self) -> None:
        """Drop the robot's contact manifolds, as in a world where it was just loaded.

        Setting a link's collision filter makes PyBullet replace its broadphase proxy, which
        deletes every overlapping pair of that link with its cached contact points (a point
        still valid at the new pose would otherwise survive the reset and push the robot on the
        first step). The group is the one the URDF loader gives the links of a movable body
        (Bullet's DefaultFilter), the mask every other group, so the robot meets the floor and
        the obstacles and no other robot; links are refreshed in load order, so the new
        proxies are ordered as in a fresh world.
        """
        for link in self._robot_links:
            pybullet.setCollisionFilterGroupMask(self._robot_id, link, _ROBOT_FILTER_GROUP,
                                                 _ROBOT_FILTER_MASK, physicsClientId=self._client)

    # -- interface --------------------------------------------------------------------------
    def reset(self, poses: Optional[np.ndarray] = None, seed: Optional[int] = None) -> SimState:
        """Put the robot at rest at ``poses`` (1, 3) or the start pose; time restarts at 0.

        The world is reset in place (see the class docstring): the state and the run that
        follows equal those of a freshly built world. ``seed`` reseeds the lidar noise (as
        Gymnasium's ``reset(seed=...)``); without it the noise stream continues from the
        previous episode.
        """
        if seed is not None:
            self._seed = seed
            self._rng = np.random.default_rng(seed)
        pose = as_poses(poses, 1, self.start_pose)[0]
        self._place(pose)
        self._state = self._observe(collision=False)
        return self._state

    def _goal(self, commands: Any) -> Tuple[float, float]:
        """Return the command (v, omega) of ``step``, clamped as :func:`sanitize_commands` does.

        A finite (1, 2) float array, what every caller passes, is clamped on Python floats
        (the same values, without the array round trip); anything else goes through
        sanitize_commands, which also names a bad shape.
        """
        if type(commands) is np.ndarray and commands.shape == (1, 2) \
                and commands.dtype == np.float64:
            v, w = float(commands[0, 0]), float(commands[0, 1])
            if math.isfinite(v) and math.isfinite(w):
                v_max, w_max = self._limit_v, self._limit_w
                return min(max(v, -v_max), v_max), min(max(w, -w_max), w_max)
        cmd, _ = sanitize_commands(commands, 1, self._limits)
        return float(cmd[0, 0]), float(cmd[0, 1])

    def step(self, commands: np.ndarray) -> SimState:
        """Advance one control period with commands (1, 2) = (v [m/s], omega [rad/s])."""
        if len(self._members) > 1:
            raise RuntimeError('this robot shares its PyBullet world with %d others: step them '
                               'all at once with BulletSim.step_together'
                               % (len(self._members) - 1))
        return BulletSim.step_together([self], [commands])[0]

    @staticmethod
    def step_together(sims: Sequence['BulletSim'], commands: Sequence[Any]) -> List[SimState]:
        """Advance every robot of one PyBullet world one control period; their new states.

        ``sims``: all the sims of the world (the host and those that joined it), in any
        order; ``commands[i]``: the (1, 2) command of ``sims[i]``. Each robot gets exactly the
        wheel commands, physics steps and contact checks that :meth:`step` gives a robot
        alone in its world.
        """
        if not sims or len(commands) != len(sims):
            raise ValueError('step_together: one command per sim, got %d sims and %d commands'
                             % (len(sims), len(commands)))
        first = sims[0]
        if len(sims) != len(first._members) or any(
                s._client != first._client or s not in first._members for s in sims):
            raise ValueError('step_together: pass every sim of one PyBullet world, once each '
                             '(%d sims share this one)' % len(first._members))
        cid = first._client
        dt = first.physics_timestep
        goals = [sim._goal(c) for sim, c in zip(sims, commands)]
        checks = [sim._near_obstacle() for sim in sims]
        targets = [sim._target for sim in sims]
        collided = [False] * len(sims)
        for _ in range(first.substeps):
            for i, sim in enumerate(sims):
                target, (goal_v, goal_w) = targets[i], goals[i]
                if target[0] != goal_v or target[1] != goal_w:
                    ramp_v, ramp_w = sim._max_ramp
                    target = (target[0] + min(max(goal_v - target[0], -ramp_v), ramp_v),
                              target[1] + min(max(goal_w - target[1], -ramp_w), ramp_w))
                    sim._apply_wheels(target)
                    targets[i] = target
            pybullet.stepSimulation(physicsClientId=cid)
            for i, sim in enumerate(sims):
                if checks[i] and not collided[i]:
                    collided[i] = sim._touching_obstacle()
        states = []
        for sim, target, hit in zip(sims, targets, collided):
            sim._target = target
            sim._time += sim.substeps * dt
            sim._state = sim._observe(collision=hit, previous=sim._state.pose[0])
            states.append(sim._state)
        return states

    def _near_obstacle(self) -> bool:
        """Whether an obstacle is within reach this period (else no contact query is needed)."""
        if not self._obstacle_ids:
            return False
        travel = self.substeps * self.physics_timestep * (self.robot.max_linear_velocity + 0.1)
        pose = self._state.pose
        clearance = self._field.point_clearance(float(pose[0, 0]), float(pose[0, 1]))
        return clearance < _ROBOT_REACH + travel

    def close(self) -> None:
        """Remove the robot from a shared world, or disconnect the client (idempotent)."""
        if self._client < 0:
            return
        members = self._members
        if self in members:
            members.remove(self)
        try:
            if members:  # the others go on: take only this robot out
                pybullet.removeBody(self._robot_id, physicsClientId=self._client)
            else:
                pybullet.disconnect(physicsClientId=self._client)
        except pybullet.error:
            pass
        self._client = -1

    def __enter__(self) -> 'BulletSim':
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: B902  (interpreter shutdown)
            pass

    @property
    def state(self) -> Optional[SimState]:
        """The last state returned by reset or step."""
        return self._state

    def wheel_joint_states(self) -> Tuple[np.ndarray, np.ndarray]:
        """(positions [rad], velocities [rad/s]) of (wheel_left_joint, wheel_right_joint).

        Read from the simulated wheels (PyBullet joint states): angles accumulate from 0 at
        reset, positive when the robot drives forward (the joint axes point along +y of
        base_link, as in TurtleBot3's URDF).
        """
        states = pybullet.getJointStates(self._robot_id, self._wheels,
                                         physicsClientId=self._client)
        return (np.array([s[0] for s in states], dtype=np.float64),
                np.array([s[1] for s in states], dtype=np.float64))

    def laser_scan(self, state: Optional[SimState] = None,
                   scan_time: Optional[float] = None) -> Optional[ScanFields]:
        """Return the LaserScan fields of ``lidar_model`` for ``state``'s scan (default: last).

        ``scan_time`` [s] defaults to one lidar revolution at the robot config's rate (0.2 s).
        None without lidar.
        """
        state = self._state if state is None else state
        if state is None or state.scan is None:
            return None
        period = 1.0 / self.robot.lidar.rate if scan_time is None else scan_time
        return self.lidar_model.convert(state.scan[0], period)

    @property
    def physics_client(self) -> int:
        """The PyBullet client id (for debugging and GUI tweaks; they persist across resets)."""
        return self._client

    # -- internals --------------------------------------------------------------------------
    def _apply_wheels(self, command: Any) -> None:
        v, omega = float(command[0]), float(command[1])
        half, radius, top = self._wheel_geometry
        left, right = (v - omega * half) / radius, (v + omega * half) / radius
        fastest = max(abs(left), abs(right))
        if fastest > top:
            scale = top / fastest
            left, right = left * scale, right * scale
        pybullet.setJointMotorControlArray(
            self._robot_id, self._wheels, pybullet.VELOCITY_CONTROL,
            targetVelocities=[left, right], forces=self._wheel_forces,
            physicsClientId=self._client)

    def _touching_obstacle(self) -> bool:
        contacts = pybullet.getContactPoints(bodyA=self._robot_id, physicsClientId=self._client)
        obstacles = self._obstacle_set
        return any(c[2] in obstacles for c in contacts)

    def _observe(self, collision: bool, previous: Optional[np.ndarray] = None) -> SimState:
        cid = self._client
        com, quat = pybullet.getBasePositionAndOrientation(self._robot_id, physicsClientId=cid)
        rot = np.array(pybullet.getMatrixFromQuaternion(quat)).reshape(3, 3)
        origin = np.asarray(com) - rot @ self._com_offset
        yaw = float(wrap_angle(math.atan2(rot[1, 0], rot[0, 0])))
        pose = np.array([[origin[0], origin[1], yaw]])
        if previous is None:
            twist = np.zeros((1, 2))
        else:
            # Mean velocity over the control period, as wheel odometry measures it (the
            # instantaneous body rate of a skid-steering contact jitters by a few percent).
            turn = float(wrap_angle(yaw - float(previous[2])))
            mid = previous[2] + turn / 2.0
            dx, dy = origin[0] - previous[0], origin[1] - previous[1]
            period = self.substeps * self.physics_timestep
            twist = np.array([[(dx * math.cos(mid) + dy * math.sin(mid)) / period,
                               turn / period]])
        scan = self._scan(origin, rot) if self.lidar else None
        return SimState(pose=pose, twist=twist, scan=scan,
                        collision=np.array([collision]), time=self._time)

    def _scan(self, origin: np.ndarray, rot: np.ndarray) -> np.ndarray:
        """Return the 360 ranges from base_scan at the pose (origin, rot) of base_link.

        Each beam is the ray from range_min to range_max along its direction in base_scan,
        turned with the robot (tilt included), cast in closed form against the floor and the
        obstacles, which are vertical boxes and cylinders standing on it (compiled:
        :func:`turtlebot_sim.raycast.lidar_ranges`; obstacles no taller than the sensor are not
        seen, and a beam tilted up over an obstacle's top is not modelled: it takes more than 3
        degrees of tilt within 3.5 m of the lowest, 0.4 m, box). PyBullet's ``rayTestBatch``
        on the same shapes gives the same hits, and ranges within a few millimetres (its
        convex ray cast is iterative: tested), at several times the cost.
        """
        lidar = self.robot.lidar
        sensor = origin + rot @ self._scan_offset
        dirs = self._beam_dirs @ rot.T
        # Drawn for every beam, hit or not, so the noise stream does not depend on the scene.
        noise = (self._rng.normal(0.0, self.lidar_noise_std, len(dirs))
                 if self.lidar_noise_std > 0 else self._no_noise)
        ranges = raycast.lidar_ranges(sensor, dirs, lidar.range_min, lidar.range_max, noise,
                                      self._field.cylinders, self._field.boxes)
        return ranges[None]
