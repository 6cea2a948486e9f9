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

``--third-party`` imports only the libraries (:data:`THIRD_PARTY`), which needs neither the
overlay nor the built workspace: the bootstrap runs it beside ``colcon build``.
"""
import sys

sys.dont_write_bytecode = False

import importlib  # noqa: E402  (after the switch above: these imports write .pyc too)
import os  # noqa: E402
import pkgutil  # noqa: E402
import tempfile  # noqa: E402
from typing import List  # noqa: E402

PACKAGES = ('turtlebot_sim', 'demo_recorder', 'logo_agent')
#: The libraries the packages import (at import or on demand), heaviest first.
THIRD_PARTY = ('torch', 'torch._dynamo', 'torch.utils.tensorboard', 'matplotlib.pyplot',
               'matplotlib.backends.backend_agg', 'PIL.PngImagePlugin', 'gymnasium',
               'gymnasium.envs.mujoco.hopper_v5', 'gymnasium.envs.mujoco.half_cheetah_v5',
               'gymnasium.envs.mujoco.walker2d_v5',
               'gymnasium.envs.mujoco.inverted_double_pendulum_v5', 'numba', 'pybullet',
               'rclpy', 'rosbags.rosbag2', 'rosbags.typesys', 'sb3_contrib',
               'yaml', 'tqdm', 'psutil', 'rliable.library', 'rliable.metrics')


def first_optimizer() -> None:
    """Construct a torch optimizer: the first one imports ``torch._dynamo`` (see below)."""
    torch = importlib.import_module('torch')
    torch.optim.LBFGS([torch.zeros(1, requires_grad=True)])


def exercise() -> None:
    """Make the calls that import more on their first use, in every run.

    Constructing a torch optimizer imports ``torch._dynamo`` (and sympy with it): 5.0 s
    from source, 1.3 s from .pyc files, in each process that trains. Saving a figure as PNG
    imports matplotlib's backend modules, dateutil and PIL. A step of the PyBullet obstacle
    env loads (in a fresh clone: compiles and caches) the lidar's numba functions, which
    import numba's typing and lowering modules.
    """
    first_optimizer()
    importlib.import_module('logo_agent.envs').register_all()
    env = importlib.import_module('gymnasium').make('logo_agent/BulletObstacle-v0')
    try:
        env.reset(seed=0)
        env.step(0)
    finally:
        env.close()
    plots = importlib.import_module('logo_agent.core.plots')
    plt = plots.pyplot()
    fig, ax = plt.subplots()
    ax.plot([0.0, 1.0], [1.0, 0.0], label='warm')
    ax.legend()
    with tempfile.TemporaryDirectory() as tmp:
        plots.save_figure(fig, os.path.join(tmp, 'warm.png'))
    plt.close(fig)


def import_all(names: List[str]) -> List[str]:
    """Import each module; return one line per module that failed."""
    failed = []
    for name in names:
        try:
            importlib.import_module(name)
        except Exception as exc:  # noqa: BLE001 - reported, the rest still compiles
            failed.append(f'{name}: {type(exc).__name__}: {exc}')
    return failed


def main(argv: List[str]) -> int:
    failed = import_all(list(THIRD_PARTY))
    if '--third-party' in argv:
        first_optimizer()
    else:
        for name in PACKAGES:
            package = importlib.import_module(name)
            failed += import_all([info.name for info in
                                  pkgutil.walk_packages(package.__path__, name + '.')])
        try:
            exercise()
        except Exception as exc:  # noqa: BLE001
            failed.append(f'(first calls): {type(exc).__name__}: {exc}')
    for line in failed:
        print(f'warm_bytecode: cannot import {line}', file=sys.stderr)
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
