#!/usr/bin/env python3
"""Write the .pyc files of every module the workspace's packages import (run by bootstrap).

Imports each module of turtlebot_sim, demo_recorder and logo_agent (and with them torch,
rclpy, pybullet, matplotlib...) with bytecode writing on, whatever PYTHONDONTWRITEBYTECODE
says. Where that variable is set, nothing writes .pyc files later, and every process would
compile its imports again. Compiling the whole venv instead (``compileall``) costs about
three times as much: most of its files (sympy, OpenGL, torch's compiler stack) are never
imported here.

Usage (inside the venv, with the workspace overlay sourced)::

    python scripts/warm_bytecode.py
"""
import sys

sys.dont_write_bytecode = False

import importlib  # noqa: E402  (after the switch above: these imports write .pyc too)
import os  # noqa: E402
import pkgutil  # noqa: E402
import tempfile  # noqa: E402

import gymnasium  # noqa: E402
from logo_agent.core.plots import pyplot, save_figure  # noqa: E402
from logo_agent.envs import register_all  # noqa: E402
import torch  # noqa: E402

PACKAGES = ('turtlebot_sim', 'demo_recorder', 'logo_agent')
#: Imported on demand at run time, not by any module of the packages at import.
ALSO = ('matplotlib.backends.backend_agg', 'torch.utils.tensorboard',
        'gymnasium.envs.mujoco.hopper_v5', 'gymnasium.envs.mujoco.half_cheetah_v5',
        'gymnasium.envs.mujoco.walker2d_v5', 'gymnasium.envs.mujoco.inverted_double_pendulum_v5')


def exercise() -> None:
    """Make the calls that import more on their first use, in every run.

    Constructing a torch optimizer imports ``torch._dynamo`` (and sympy with it): 5.0 s
    from source, 1.3 s from .pyc files, in each process that trains. Saving a figure as PNG
    imports matplotlib's backend modules, dateutil and PIL. A step of the PyBullet obstacle
    env loads (in a fresh clone: compiles and caches) the lidar's numba functions, which
    import numba's typing and lowering modules.
    """
    torch.optim.LBFGS([torch.zeros(1, requires_grad=True)])
    register_all()
    env = gymnasium.make('logo_agent/BulletObstacle-v0')
    try:
        env.reset(seed=0)
        env.step(0)
    finally:
        env.close()
    plt = pyplot()
    fig, ax = plt.subplots()
    ax.plot([0.0, 1.0], [1.0, 0.0], label='warm')
    ax.legend()
    with tempfile.TemporaryDirectory() as tmp:
        save_figure(fig, os.path.join(tmp, 'warm.png'))
    plt.close(fig)


def main() -> int:
    failed = []
    for name in PACKAGES:
        package = importlib.import_module(name)
        for info in pkgutil.walk_packages(package.__path__, name + '.'):
            try:
                importlib.import_module(info.name)
            except Exception as exc:  # noqa: BLE001 - reported, the rest still compiles
                failed.append(f'{info.name}: {type(exc).__name__}: {exc}')
    for name in ALSO:
        try:
            importlib.import_module(name)
        except Exception as exc:  # noqa: BLE001
            failed.append(f'{name}: {type(exc).__name__}: {exc}')
    try:
        exercise()
    except Exception as exc:  # noqa: BLE001
        failed.append(f'(first calls): {type(exc).__name__}: {exc}')
    for line in failed:
        print(f'warm_bytecode: cannot import {line}', file=sys.stderr)
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())
