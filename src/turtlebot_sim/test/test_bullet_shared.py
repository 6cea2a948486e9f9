"""Robots sharing one PyBullet world (``physics_host``) move exactly as robots alone in theirs."""
from typing import List

import numpy as np
import pytest
from turtlebot_sim.bullet import BulletSim

ROBOTS = 4
STEPS = 300


def drive(shared: bool, world: str = 'obstacle') -> np.ndarray:
    """Drive four robots on seeded random commands at the cylinder ahead; return the log.

    Each robot is reset (to a fresh seed) after a collision, or at random: the robots'
    episodes are out of step. Returns every step's (pose, twist, scan, collision) of every robot.
    """
    sims: List[BulletSim] = []
    try:
        for i in range(ROBOTS):
            host = sims[0] if shared and sims else None
            sims.append(BulletSim(world=world, seed=i, physics_host=host))
        for i, sim in enumerate(sims):
            sim.reset(seed=10 + i)
        rng = np.random.default_rng(1)
        rows = []
        for _ in range(STEPS):
            commands = [np.array([[rng.uniform(0.1, 0.22), rng.uniform(-1.0, 1.0)]])
                        for _ in sims]
            if shared:
                states = BulletSim.step_together(sims, commands)
            else:
                states = [sim.step(c) for sim, c in zip(sims, commands)]
            rows.append(np.concatenate([
                np.concatenate([s.pose[0], s.twist[0], s.scan[0], s.collision])
                for s in states]))
            for sim, state in zip(sims, states):
                if state.collision[0] or rng.random() < 0.01:
                    sim.reset(seed=int(rng.integers(100)))
        return np.array(rows)
    finally:
        for sim in sims:
            sim.close()


def test_robots_in_one_world_move_collide_and_scan_as_each_alone() -> None:
    alone, together = drive(shared=False), drive(shared=True)
    collisions = alone[:, 365::366]
    assert collisions.sum() >= 8   # contacts and resets were part of the comparison
    np.testing.assert_array_equal(together, alone)


def test_a_shared_world_is_stepped_only_as_a_whole() -> None:
    host = BulletSim(world='obstacle', lidar=False)
    guest = BulletSim(world='obstacle', lidar=False, physics_host=host)
    try:
        stop = np.zeros((1, 2))
        with pytest.raises(RuntimeError, match='step_together'):
            host.step(stop)
        with pytest.raises(ValueError, match='every sim of one PyBullet world'):
            BulletSim.step_together([host], [stop])
        with pytest.raises(ValueError, match='one command per sim'):
            BulletSim.step_together([host, guest], [stop])
        states = BulletSim.step_together([guest, host], [stop, stop])
        assert [s.time for s in states] == pytest.approx([0.1, 0.1])
        guest.close()   # the host's world goes on without the guest's robot
        assert host.step(stop).time == pytest.approx(0.2)
    finally:
        guest.close()
        host.close()


def test_only_sims_of_the_same_world_and_physics_share_one() -> None:
    host = BulletSim(world='obstacle', lidar=False)
    try:
        with pytest.raises(ValueError, match='other obstacles'):
            BulletSim(world='empty', lidar=False, physics_host=host)
        with pytest.raises(ValueError, match='physics_timestep differs'):
            BulletSim(world='obstacle', lidar=False, physics_timestep=1 / 120,
                      physics_host=host)
        with pytest.raises(ValueError, match='open BulletSim'):
            BulletSim(world='obstacle', lidar=False, physics_host='host')
    finally:
        host.close()
