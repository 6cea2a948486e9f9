"""Gymnasium environments of logo_agent, registered when this package is imported.

``import logo_agent.envs`` registers every id (gymnasium's own pattern; rl-zoo3's
``--gym-packages logo_agent.envs`` relies on it); ``register_all()`` does it again
(idempotent). The ``logo_agent/`` ids: the TurtleBot3 tasks on the kinematic, PyBullet and
ROS backends (``logo_agent.envs.robot``: ``logo_agent/Waypoint-v0``, ``logo_agent/Obstacle-v0``,
``logo_agent/KinematicWaypoint-v0``, ...), and the paper's sparse MuJoCo tasks
(``logo_agent.envs.mujoco_sparse``: ``logo_agent/HopperSparse-v5``, ...; also registered as
SparseHopper-v5, SparseHalfCheetah-v5, SparseWalker2d-v5, DelayedInvertedDoublePendulum-v5).
"""
from logo_agent.envs import mujoco_sparse, robot


def register_all() -> None:

    mujoco_sparse.register()
    robot.register()


register_all()
