"""BulletSim resets in place: same state and run as a fresh world, no residue, no memory growth."""
import ctypes
import ctypes.util
import dataclasses
import math
from typing import Callable, List, Sequence

import numpy as np
import pybullet
import pytest
from turtlebot_sim.bullet import BulletSim
from turtlebot_sim.types import SimState
from turtlebot_sim.worlds import load_world

START = (0.0, 0.0, math.pi / 2)
AHEAD = [0.22, 0.0]          # full speed straight on: from START into the cylinder at (0, 0.5)


def commands(seed: int, steps: int = 25) -> List[Sequence[float]]:
    """Random commands within the limits, then straight on (into whatever is ahead)."""
    rng = np.random.default_rng(seed)
    return list(rng.uniform([-0.1, -2.8], [0.22, 2.8], (steps, 2))) + [AHEAD] * 15


def rollout(sim: BulletSim, state: SimState, cmds: Sequence[Sequence[float]]) -> List[SimState]:
    return [state] + [sim.step(np.array([c])) for c in cmds]


def assert_same(run: List[SimState], fresh: List[SimState], case: str) -> None:
    assert len(run) == len(fresh)
    for a, b in zip(run, fresh):
        for field in ('pose', 'twist', 'scan', 'collision'):
            assert np.array_equal(getattr(a, field), getattr(b, field)), \
                '%s: %s differs at t = %.1f s' % (case, field, a.time)
        assert a.time == b.time


def test_reset_in_place_equals_a_fresh_world() -> None:
    """After any history, a reset and its run are bit-identical to a fresh world's.

    Fresh world: built at that pose with that seed. Compared: pose, twist, lidar scan (noise
    on), collision flags, time.
    """
    sim = BulletSim(world='obstacle', lidar=True, lidar_noise_std=0.01, seed=0)
    try:
        for i, case in enumerate(('start pose', 'crash end pose', 'random pose')):
            crash = rollout(sim, sim.reset(), [AHEAD] * 40)
            assert all(s.collision[0] for s in crash[-10:])    # pressed against the cylinder
            # At the crash end pose the cached contact points would still be valid.
            pose = {'start pose': START, 'crash end pose': tuple(crash[-1].pose[0]),
                    'random pose': (0.6, 0.1, 2.0)}[case]
            cmds = commands(seed=i)
            run = rollout(sim, sim.reset(poses=np.array([pose]), seed=10 + i), cmds)
            # The same obstacles with the robot loaded at that pose (a start_pose argument
            # would move the obstacles with the start: the world frame rule).
            here = dataclasses.replace(load_world('obstacle'), start_pose=pose)
            fresh_sim = BulletSim(world=here, lidar=True, lidar_noise_std=0.01, seed=10 + i)
            try:
                assert_same(run, rollout(fresh_sim, fresh_sim.state, cmds),
                            'reset to the %s after a crash' % case)
            finally:
                fresh_sim.close()
        # A long rest (PyBullet may put still bodies to sleep), a reset, a short rest, a drive.
        rollout(sim, sim.reset(poses=np.array([(0.6, 0.1, 2.0)])), [[0.0, 0.0]] * 40)
        sim.reset()
        cmds = [[0.0, 0.0]] * 19 + commands(seed=7)
        run = rollout(sim, sim.reset(seed=3), cmds)                 # two resets in a row
        fresh_sim = BulletSim(world='obstacle', lidar=True, lidar_noise_std=0.01, seed=3)
        try:
            assert_same(run, rollout(fresh_sim, fresh_sim.state, cmds), 'rest, reset twice')
        finally:
            fresh_sim.close()
    finally:
        sim.close()


def test_reset_after_a_collision_leaves_no_contact_or_motion() -> None:
    sim = BulletSim(world='obstacle', lidar=False)
    cid, robot, cylinder = sim.physics_client, sim._robot_id, sim._obstacle_ids[0]
    try:
        sim.reset()
        for _ in range(60):
            if sim.step(np.array([AHEAD])).collision[0]:
                break
        assert sim.state.collision[0]
        assert pybullet.getContactPoints(bodyA=robot, bodyB=cylinder, physicsClientId=cid)
        assert np.linalg.norm(pybullet.getBaseVelocity(robot, physicsClientId=cid)[0]) > 0.01

        state = sim.reset()
        assert pybullet.getContactPoints(bodyA=robot, physicsClientId=cid) == ()
        for velocity in pybullet.getBaseVelocity(robot, physicsClientId=cid):
            assert velocity == (0.0, 0.0, 0.0)
        for joint in range(pybullet.getNumJoints(robot, physicsClientId=cid)):
            assert pybullet.getJointState(robot, joint, physicsClientId=cid)[:2] == (0.0, 0.0)
        np.testing.assert_allclose(state.pose, [START], atol=1e-9)
        assert not state.twist.any() and not state.collision[0] and state.time == 0.0

        still = [sim.step(np.zeros((1, 2))) for _ in range(10)]
        assert not any(s.collision[0] for s in still)
        assert np.abs(still[-1].twist).max() < 1e-3
        assert np.abs(still[-1].pose - state.pose).max() < 1e-3
    finally:
        sim.close()


class _MallInfo2(ctypes.Structure):
    _fields_ = [(name, ctypes.c_size_t) for name in (
        'arena', 'ordblks', 'smblks', 'hblks', 'hblkhd', 'usmblks', 'fsmblks', 'uordblks',
        'fordblks', 'keepcost')]


def _malloc_in_use_kib() -> float:
    """Bytes handed out by glibc malloc and not freed (all arenas plus mmapped chunks) [KiB]."""
    try:
        mallinfo2 = ctypes.CDLL(ctypes.util.find_library('c') or 'libc.so.6').mallinfo2
    except (OSError, AttributeError):
        pytest.skip('needs glibc >= 2.33 (mallinfo2) to count allocated bytes')
    mallinfo2.restype = _MallInfo2
    info = mallinfo2()
    return (info.uordblks + info.hblkhd) / 1024.0


def _growth_kib(cycle: Callable[[], None], cycles: int = 300, warmup: int = 30) -> float:
    for _ in range(warmup):
        cycle()
    before = _malloc_in_use_kib()
    for _ in range(cycles):
        cycle()
    return _malloc_in_use_kib() - before


#: Growth of malloc'd memory allowed over 300 reset + 20 step cycles. Measured: the pre-fix
#: reset (rebuild the world) 5257 KiB in every run, the reset in place 0 (RSS: 7.7 MiB and 0 in
#: a fresh process, benchmarks/sim_memory.py). Allocated bytes, not RSS, because in a test
#: process heap holes left by earlier tests absorb part of a leak (one full-suite run showed
#: 1.3 MiB of RSS growth for the 7.7 MiB leak).
GROWTH_BOUND_KIB = 2048.0


def test_resets_do_not_grow_memory() -> None:
    """300 reset + 20 step cycles stay within the bound; the pre-fix rebuild exceeds it."""
    command = np.array([[0.2, 0.5]])

    def run(sim: BulletSim, reset: Callable[[BulletSim], object]) -> float:
        def cycle() -> None:
            reset(sim)
            for _ in range(20):
                sim.step(command)
        try:
            return _growth_kib(cycle)
        finally:
            sim.close()

    def rebuild(sim: BulletSim) -> None:
        pybullet.resetSimulation(physicsClientId=sim.physics_client)
        sim._build()
        sim._load_robot()
        sim._place(np.asarray(sim.start_pose))

    in_place = run(BulletSim(world='empty', lidar=False), BulletSim.reset)
    assert in_place < GROWTH_BOUND_KIB, \
        'malloc in use grew %.0f KiB over 300 resets (bound %.0f KiB)' % (
            in_place, GROWTH_BOUND_KIB)
    # The measurement detects the leak it guards against.
    rebuilt = run(BulletSim(world='empty', lidar=False), rebuild)
    assert rebuilt > GROWTH_BOUND_KIB, \
        'the pre-fix rebuild grew only %.0f KiB: is this a PyBullet without the leak?' % rebuilt


def test_obstacles_stay_put_across_resets() -> None:
    """The world is built once, so pushing must not move an obstacle (they are static)."""
    sim = BulletSim(world='cluttered', lidar=False)
    cid = sim.physics_client
    try:
        before = [pybullet.getBasePositionAndOrientation(b, physicsClientId=cid)
                  for b in sim._obstacle_ids]
        for pose in ([1.7, 0.0, 0.0], [0.0, -1.7, -math.pi / 2]):    # facing a wall
            sim.reset(poses=np.array([pose]))
            for _ in range(30):
                sim.step(np.array([AHEAD]))
            assert sim.state.collision[0]
        sim.reset()
        after = [pybullet.getBasePositionAndOrientation(b, physicsClientId=cid)
                 for b in sim._obstacle_ids]
        assert after == before
    finally:
        sim.close()
