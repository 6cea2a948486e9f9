"""The workspace's import structure: layers that only import downward, no cycles, ROS at the edge.

Read from the sources with ``ast`` (nothing is imported), so the rules hold for every module,
including the ones no test happens to import:

* ``logo_agent``'s layers, lowest first: core (``core``, ``tasks``, ``algo``), ``envs``,
  ``training``, ``experiments``, then ``nodes`` and ``cli``. A module imports only its own
  layer or lower ones. ``turtlebot_sim`` and ``demo_recorder`` sit below all of them and never
  import ``logo_agent``; ``demo_recorder`` (bag IO and the node skeleton every node runs on)
  sits below ``turtlebot_sim`` and never imports it.
* No import cycle among the workspace's modules, counting imports inside functions.
* rclpy and ROS message packages only in the modules that are ROS nodes or the ROS backend.
* Ray (and Optuna) only in the experiments layer: never in the core, envs, training, nodes.
* Imports sit at module level. The exceptions are optional heavy dependencies, each named in
  ``LAZY_ALLOWED`` and each with a comment saying why, on its line or the line above.
"""
import ast
import os
from pathlib import Path
import subprocess
import sys
from typing import Dict, Iterable, List, Set, Tuple

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ('logo_agent', 'turtlebot_sim', 'demo_recorder')
#: The packages, lowest first: a module imports only its own package or lower ones.
PACKAGE_RANK = {'demo_recorder': 0, 'turtlebot_sim': 1, 'logo_agent': 2}

#: logo_agent's layers, lowest first (a sub-package or top-level module -> rank).
LAYERS: Dict[str, int] = {
    'core': 0, 'tasks': 0, 'algo': 0,
    'envs': 1,
    'training': 2,
    'experiments': 3,
    'nodes': 4, 'cli': 4,
}
#: Modules that may import rclpy or ROS interface packages.
ROS_MODULES = {
    'logo_agent.envs.ros',
    'turtlebot_sim.sim_node',
    'demo_recorder.record_node', 'demo_recorder.replay_node',
    'demo_recorder.node_skeleton',  # what every node shares (rcl parses --ros-args)
}
ROS_PREFIXES = ('logo_agent.nodes.',)
ROS_TOP_LEVEL = {'rclpy', 'builtin_interfaces', 'geometry_msgs', 'nav_msgs', 'sensor_msgs',
                 'std_msgs', 'std_srvs', 'rosgraph_msgs', 'diagnostic_msgs', 'rcl_interfaces',
                 'tf2_msgs'}
#: Ray (an optional extra for many runs) and what it brings, and who may import them.
RAY_TOP_LEVEL = {'ray', 'optuna'}
RAY_MODULES = ('logo_agent.experiments.',)
#: Imports allowed inside functions: optional or heavy dependencies, loaded only when used.
LAZY_ALLOWED = (
    'torch', 'matplotlib', 'ament_index_python', 'rosbags', 'tf2_msgs',
    'logo_agent.core.checkpoint',   # torch, from the torch-free inference module
    'logo_agent.envs.ros',          # rclpy, for the ros backend only
    'turtlebot_sim.bullet',         # pybullet prints a banner on import
    'turtlebot_sim.kinematic',
    'rliable', 'scipy',             # the results' statistics: about 2 s to import (arch, pandas)
    'logo_agent.core.sb3_policy',   # stable_baselines3, for an SB3 pi_b only
    'logo_agent.core.minari_demos',  # minari (optional extra), for minari: datasets only
    'logo_agent.experiments.ray_engine',  # ray (optional extra): --executor ray, sweep
    'onnx',                         # optional extras (requirements-extras.txt): logo export
)


def module_files(root: Path = ROOT / 'src') -> Dict[str, Path]:
    """Map each package module name to its source file."""
    out = {}
    for pkg in PACKAGES:
        base = root / pkg / pkg
        for path in base.rglob('*.py'):
            rel = path.relative_to(base.parent).with_suffix('')
            parts = list(rel.parts)
            if parts[-1] == '__init__':
                parts.pop()
            out['.'.join(parts)] = path
    return out


class Import:
    """One import statement: the importing module, the imported name, where, and how."""

    def __init__(self, module: str, target: str, line: int, local: bool, commented: bool):
        self.module, self.target, self.line = module, target, line
        self.local, self.commented = local, commented

    def __repr__(self) -> str:
        where = 'inside a function' if self.local else 'at module level'
        return f'{self.module}:{self.line} imports {self.target} ({where})'


def imports_of(module: str, path: Path, known: Iterable[str]) -> List[Import]:
    """Every import in ``path``, resolved to module names (``from a import b`` -> ``a.b``)."""
    known = set(known)
    source = path.read_text(encoding='utf-8')
    lines = source.split('\n')
    tree = ast.parse(source)
    parents: Dict[ast.AST, ast.AST] = {}
    for node in ast.walk(tree):
        for child in ast.iter_child_nodes(node):
            parents[child] = node

    def in_function(node: ast.AST) -> bool:
        while node in parents:
            node = parents[node]
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                return True
        return False

    def commented(node: ast.AST) -> bool:
        here = lines[node.lineno - 1]
        above = lines[node.lineno - 2] if node.lineno > 1 else ''
        return '#' in here or above.strip().startswith('#')

    package = module if path.name == '__init__.py' else module.rpartition('.')[0]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ''
            if node.level:
                anchor = package.split('.')[:len(package.split('.')) - node.level + 1]
                base = '.'.join(anchor + ([base] if base else []))
            targets = []
            for alias in node.names:
                sub = f'{base}.{alias.name}'
                targets.append(sub if sub in known else base)
        else:
            continue
        for target in targets:
            found.append(Import(module, target, node.lineno, in_function(node), commented(node)))
    return found


def layer_of(module: str) -> Tuple[str, int]:
    """Return (package, rank) of a workspace module; logo_agent's rank comes from LAYERS."""
    parts = module.split('.')
    if parts[0] != 'logo_agent':
        return parts[0], -1
    if len(parts) == 1:
        return 'logo_agent', 0
    return 'logo_agent', LAYERS[parts[1]]


def check(modules: Dict[str, Path]) -> List[str]:
    """Return every violation of the rules in the module docstring, one line each."""
    problems = []
    graph: Dict[str, Set[str]] = {m: set() for m in modules}
    for module, path in sorted(modules.items()):
        for imp in imports_of(module, path, modules):
            top = imp.target.split('.')[0]
            if imp.local and not (imp.target.startswith(LAZY_ALLOWED) and imp.commented):
                problems.append(f'{imp}: move it to module level, or name the optional '
                                'dependency in LAZY_ALLOWED with a comment saying why')
            if top in RAY_TOP_LEVEL and not module.startswith(RAY_MODULES):
                problems.append(f'{imp}: Ray is imported only by the experiments layer and '
                                'above (never by the core, the envs, training or the nodes)')
            ros_allowed = module in ROS_MODULES or module.startswith(ROS_PREFIXES)
            if top in ROS_TOP_LEVEL and not ros_allowed:
                problems.append(f'{imp}: ROS is imported only by nodes and the ROS backend')
            target = imp.target
            while target and target not in modules:
                target = target.rpartition('.')[0]
            if not target or target == module:
                continue
            graph[module].add(target)
            (src_pkg, src_rank), (dst_pkg, dst_rank) = layer_of(module), layer_of(target)
            if PACKAGE_RANK[dst_pkg] > PACKAGE_RANK[src_pkg]:
                problems.append(f'{imp}: {src_pkg} must not depend on {dst_pkg}')
            elif src_pkg == dst_pkg == 'logo_agent' and dst_rank > src_rank:
                problems.append(f'{imp}: upward import (layer {src_rank} -> {dst_rank})')
    for cycle in cycles(graph):
        problems.append('import cycle: ' + ' -> '.join(cycle + [cycle[0]]))
    return problems


def cycles(graph: Dict[str, Set[str]]) -> List[List[str]]:
    """Strongly connected components of more than one module (Tarjan), each sorted."""
    index: Dict[str, int] = {}
    low: Dict[str, int] = {}
    stack: List[str] = []
    on_stack: Set[str] = set()
    found = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in sorted(graph.get(node, ())):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = []
            while True:
                top = stack.pop()
                on_stack.discard(top)
                component.append(top)
                if top == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def test_the_workspace_follows_the_import_rules():
    problems = check(module_files())
    assert not problems, '\n'.join(problems)


def _tree(tmp_path: Path, files: Dict[str, str]) -> Dict[str, Path]:
    for rel, text in files.items():
        path = tmp_path / 'src' / 'logo_agent' / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding='utf-8')
    return module_files(tmp_path / 'src')


BASE = {'logo_agent/__init__.py': '', 'logo_agent/experiments/__init__.py': '',
        'logo_agent/envs/__init__.py': '', 'logo_agent/core/__init__.py': ''}


def test_a_cycle_hidden_in_a_function_is_found(tmp_path):
    # The old pipeline <-> report pair: report took names back from pipeline at call time.
    modules = _tree(tmp_path, {**BASE,
                               'logo_agent/experiments/pipeline.py':
                                   'from logo_agent.experiments import report\n',
                               'logo_agent/experiments/report.py':
                                   'def f():\n    from logo_agent.experiments.pipeline '
                                   'import LABELS  # lazy\n'})
    problems = check(modules)
    assert any(p.startswith('import cycle: logo_agent.experiments.pipeline -> '
                            'logo_agent.experiments.report') for p in problems), problems
    assert any('move it to module level' in p for p in problems)


def test_a_lazy_cycle_between_env_modules_is_found_even_when_allowed(tmp_path):
    # The old envs/robot.py <-> envs/robot_ros.py pair: the ROS backend imported the env
    # module, which imported the ROS backend inside its backend factory.
    modules = _tree(tmp_path, {**BASE,
                               'logo_agent/envs/robot.py':
                                   'def make():\n    # rclpy only for the ros backend\n'
                                   '    from logo_agent.envs.ros import RosBackend\n',
                               'logo_agent/envs/ros.py':
                                   'from logo_agent.envs.robot import Reading\n'})
    problems = check(modules)
    assert problems == ['import cycle: logo_agent.envs.robot -> logo_agent.envs.ros -> '
                        'logo_agent.envs.robot']


def test_upward_imports_and_ros_outside_nodes_are_found(tmp_path):
    modules = _tree(tmp_path, {**BASE,
                               'logo_agent/core/config.py':
                                   'from logo_agent.experiments import plan\nimport rclpy\n',
                               'logo_agent/experiments/plan.py': 'X = 1\n'})
    problems = check(modules)
    assert len(problems) == 2
    assert 'upward import (layer 0 -> 3)' in problems[0] or 'upward' in problems[1]
    assert any('ROS is imported only by nodes' in p for p in problems)


@pytest.mark.parametrize('module', ['logo_agent.nodes.policy_node',
                                    'logo_agent.core.inference'])
def test_the_policy_node_runs_without_torch(module):
    # The node deploys on a robot with numpy and PyYAML only (and the ROS client library).
    code = (f'import sys, {module}\n'
            'heavy = [m for m in ("torch", "gymnasium", "pybullet", "rosbags", "numba", "ray", '
            '"onnx", "onnxruntime", "minari", "optuna") '
            'if m in sys.modules]\n'
            'print(",".join(heavy))\n')
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join([str(ROOT / 'src' / p) for p in PACKAGES]
                                        + [env.get('PYTHONPATH', '')])
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         env=env, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == '', f'{module} imports {out.stdout.strip()}'


def test_ray_below_the_experiments_layer_is_found(tmp_path):
    modules = _tree(tmp_path, {**BASE,
                               'logo_agent/core/config.py': 'import ray\n',
                               'logo_agent/experiments/plan.py': 'from ray import tune\n'})
    problems = check(modules)
    assert len(problems) == 1 and 'logo_agent.core.config:1 imports ray' in problems[0]


def test_a_package_that_imports_a_higher_one_is_found(tmp_path):
    for rel, text in {'demo_recorder/demo_recorder/__init__.py': '',
                      'demo_recorder/demo_recorder/reader.py':
                          'from turtlebot_sim.types import ConfigError\n',
                      'turtlebot_sim/turtlebot_sim/__init__.py': '',
                      'turtlebot_sim/turtlebot_sim/types.py':
                          'from demo_recorder.reader import BagError\n'}.items():
        path = tmp_path / 'src' / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding='utf-8')
    problems = check(module_files(tmp_path / 'src'))
    assert any('demo_recorder.reader:1 imports turtlebot_sim.types' in p
               and 'demo_recorder must not depend on turtlebot_sim' in p for p in problems)
    assert not any('turtlebot_sim must not depend' in p for p in problems)
