"""Gymnasium environments of logo_agent; ``register_all()`` registers every id (idempotent).

MuJoCo: SparseHopper-v5, SparseHalfCheetah-v5, SparseWalker2d-v5,
DelayedInvertedDoublePendulum-v5 (``logo_agent.envs.mujoco_sparse``). The robot envs
(``logo_agent.envs.robot``) are wired in here at merge.
"""


def register_all() -> None:
    from logo_agent.envs import mujoco_sparse

    mujoco_sparse.register()
