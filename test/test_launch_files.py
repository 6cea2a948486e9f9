"""The launch files and manifests that apt-ROS users rely on, checked as data.

There is no ``launch`` wheel on PyPI, so the launch files cannot run here: each
``src/<pkg>/launch/*.launch.py`` is parsed with ``ast`` and checked against the colcon install
layout that ``ros2 launch`` uses:

- it defines ``generate_launch_description()`` and is installed to ``share/<pkg>/launch/``;
- every ``Node(package=..., executable=...)`` names an executable at
  ``install/<pkg>/lib/<pkg>/<exe>`` or one of EXTERNAL_EXECUTABLES (apt packages);
- every ``ExecuteProcess`` runs one of EXTERNAL_COMMANDS;
- every path built as ``os.path.join(get_package_share_directory(pkg), 'dir', 'file')`` (also
  through a variable, or as a launch argument's default) exists in ``install/<pkg>/share/<pkg>/``
  and resolves to a file of this repository;
- every ``LaunchConfiguration('name')`` (also through a helper whose parameter it is) refers to
  a ``DeclareLaunchArgument('name')`` of the same file, and every declared argument has a
  default and is used;
- every parameter a node is given (dict keys, params-file keys) is one that node declares, and
  a params file's top-level key is the node's name;
- no launch argument is coerced to a list type (``List[float]``): launch_ros refuses
  ``[1, 0]`` there, while the node takes it; lists go as text, which the node parses.

Launch files must keep their path and argument expressions that simple, so this stays sure.
The manifests must name only rosdep keys or workspace packages, never torch, and must cover
everything the policy node imports on a robot.
"""
import ast
import importlib.util
import os
from pathlib import Path
import re
import shlex
import subprocess
import sys
from typing import Dict, List, Optional, Set, Tuple

from catkin_pkg.package import parse_package
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
# Shared by the tests that read the docs' commands (pytest imports in importlib mode).
_spec = importlib.util.spec_from_file_location('doc_commands', ROOT / 'test' / 'helpers' /
                                               'doc_commands.py')
_doc_module = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_doc_module)
doc_commands = _doc_module.doc_commands
INSTALL = ROOT / 'install'
PACKAGES = ('logo_agent', 'turtlebot_sim', 'demo_recorder')
EXPECTED_LAUNCH_FILES = {
    'turtlebot_sim': {'sim_policy.launch.py'},
    'logo_agent': {'learner_sims.launch.py', 'policy_robot.launch.py', 'cmd_vel_mux.launch.py'},
    'demo_recorder': {'record.launch.py'},
}
# Executables of other (apt) packages that our launch files start, with the parameters they
# accept (None: any, e.g. twist_mux declares whatever its params file holds).
EXTERNAL_EXECUTABLES: Dict[Tuple[str, str], Optional[Set[str]]] = {
    # ros-jazzy-robot-state-publisher; sim_policy.launch.py starts it only where installed.
    ('robot_state_publisher', 'robot_state_publisher'): {
        'robot_description', 'use_sim_time', 'publish_frequency', 'frame_prefix',
        'ignore_timestamp'},
    # ros-jazzy-twist-mux; cmd_vel_mux.launch.py.
    ('twist_mux', 'twist_mux'): None,
}
# Programs ExecuteProcess may run (the ros2 CLI of an apt ROS install).
EXTERNAL_COMMANDS = {'ros2'}
# The sources that declare each of our executables' parameters (declare_parameter calls, the
# keys of a module-level PARAMETERS dict, and the fields of the dataclass configs the node
# declares from).
PARAMETER_SOURCES = {
    ('logo_agent', 'policy'): ['src/logo_agent/logo_agent/nodes/policy_node.py'],
    ('logo_agent', 'learner'): ['src/logo_agent/logo_agent/nodes/learner_node.py',
                                'src/logo_agent/logo_agent/nodes/learner_setup.py'],
    ('turtlebot_sim', 'sim'): ['src/turtlebot_sim/turtlebot_sim/sim_node.py',
                               'src/turtlebot_sim/turtlebot_sim/node_config.py'],
    ('demo_recorder', 'record'): ['src/demo_recorder/demo_recorder/record_node.py'],
}
COMMON_PARAMETERS = {'use_sim_time'}
# rosdep keys our manifests may use, each checked in ros/rosdistro (commit 8468e88, 2026-08-22):
# ROS packages released in jazzy/distribution.yaml, system keys in rosdep/python.yaml.
ROSDEP_KEYS = {
    'rclpy', 'ament_index_python', 'builtin_interfaces', 'rcl_interfaces', 'std_msgs',
    'geometry_msgs', 'nav_msgs', 'sensor_msgs', 'std_srvs', 'diagnostic_msgs',
    'rosgraph_msgs', 'tf2_msgs', 'launch', 'launch_ros', 'python3-numpy', 'python3-yaml',
    'python3-pytest', 'python3-numba',
}
# What a robot's `rosdep install` may pull: rclpy and the ROS packages it starts with, the
# message packages, numpy, PyYAML, and pytest for the tests. Nothing of training or simulation.
ROBOT_ROS_KEYS = {'rclpy', 'ament_index_python', 'launch', 'launch_ros', 'std_srvs',
                  'rcl_interfaces', 'builtin_interfaces'}
ROBOT_SYSTEM_KEYS = {'python3-numpy', 'python3-yaml', 'python3-pytest'}
# rosdep evaluates manifest conditions against the environment of a sourced Jazzy.
ROS_ENVIRONMENT = {'ROS_VERSION': '2', 'ROS_DISTRO': 'jazzy', 'ROS_PYTHON_VERSION': '3'}
# The Python module each system rosdep key installs.
ROSDEP_MODULES = {'python3-numpy': 'numpy', 'python3-yaml': 'yaml', 'python3-pytest': 'pytest',
                  'python3-numba': 'numba'}
# Modules rclpy itself brings along (its own dependencies, not ours to list).
RCLPY_BRINGS = {'rpyutils', 'rosidl_parser', 'type_description_interfaces', 'lark',
                'ros_wheels_bootstrapper', 'unique_identifier_msgs', 'action_msgs',
                'service_msgs', 'rosidl_runtime_py', 'rcl_interfaces', 'builtin_interfaces',
                'rosgraph_msgs'}


# -- reading launch files as data ---------------------------------------------------------------

class LaunchFileError(AssertionError):
    """A launch file expression this checker cannot (or must not) accept."""


def _call_name(node: ast.AST) -> str:
    """Return 'a.b.c' for a call's function expression (Name or Attribute chain), else ''."""
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if isinstance(node, ast.Name):
        parts.append(node.id)
        return '.'.join(reversed(parts))
    return ''


def _keyword(call: ast.Call, name: str) -> Optional[ast.AST]:
    return next((k.value for k in call.keywords if k.arg == name), None)


def _literal(node: Optional[ast.AST], what: str, where: str) -> str:
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value
    raise LaunchFileError(f'{where}: {what} must be a string literal')


class LaunchFile:
    """One launch file, parsed: its calls, assignments and declared arguments."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.name = (path.relative_to(ROOT).as_posix() if path.is_relative_to(ROOT)
                     else str(path))
        self.tree = ast.parse(path.read_text(encoding='utf-8'), filename=str(path))
        self.calls = [n for n in ast.walk(self.tree) if isinstance(n, ast.Call)]
        self.assignments: Dict[str, List[ast.AST]] = {}
        for node in ast.walk(self.tree):
            if isinstance(node, ast.Assign) and len(node.targets) == 1 \
                    and isinstance(node.targets[0], ast.Name):
                self.assignments.setdefault(node.targets[0].id, []).append(node.value)

    def where(self, node: ast.AST) -> str:
        return f'{self.name}:{getattr(node, "lineno", "?")}'

    def calls_to(self, *names: str) -> List[ast.Call]:
        return [c for c in self.calls if _call_name(c.func) in names]

    def functions(self) -> List[str]:
        return [n.name for n in self.tree.body if isinstance(n, ast.FunctionDef)]

    def declared_arguments(self) -> Dict[str, ast.Call]:
        declared: Dict[str, ast.Call] = {}
        for call in self.calls_to('DeclareLaunchArgument'):
            name = _literal(call.args[0] if call.args else _keyword(call, 'name'),
                            'the argument name', self.where(call))
            if name in declared:
                raise LaunchFileError(f'{self.where(call)}: argument {name!r} declared twice')
            declared[name] = call
        return declared

    def used_arguments(self) -> Dict[str, ast.AST]:
        """Return {argument name: a node using it} over LaunchConfiguration calls.

        ``LaunchConfiguration(x)`` with ``x`` a parameter of the enclosing function counts
        each call of that function, whose argument there must be a literal.
        """
        used: Dict[str, ast.AST] = {}
        helpers: Dict[str, int] = {}
        for func in ast.walk(self.tree):
            if not isinstance(func, ast.FunctionDef):
                continue
            params = [a.arg for a in func.args.args]
            for call in ast.walk(func):
                if isinstance(call, ast.Call) and _call_name(call.func) == 'LaunchConfiguration':
                    arg = call.args[0] if call.args else None
                    if isinstance(arg, ast.Name) and arg.id in params:
                        helpers[func.name] = params.index(arg.id)
        for call in self.calls_to('LaunchConfiguration'):
            arg = call.args[0] if call.args else None
            if isinstance(arg, ast.Name) and any(
                    isinstance(f, ast.FunctionDef) and f.name in helpers
                    and arg.id == f.args.args[helpers[f.name]].arg
                    for f in ast.walk(self.tree)):
                continue
            used[_literal(arg, 'a LaunchConfiguration name', self.where(call))] = call
        for name, index in helpers.items():
            for call in self.calls_to(name):
                used[_literal(call.args[index] if len(call.args) > index else None,
                              f'argument {index + 1} of {name}()', self.where(call))] = call
        return used

    def share_path(self, node: ast.AST, depth: int = 0) -> Optional[Tuple[str, Tuple[str, ...]]]:
        """Evaluate ``node`` as (package, path parts under share/<pkg>), or None if not a path.

        Accepts ``os.path.join(get_package_share_directory('pkg'), 'a', ...)``, names bound to
        such an expression, and ``LaunchConfiguration('x')`` whose argument defaults to one.
        """
        if depth > 10:
            raise LaunchFileError(f'{self.where(node)}: path expression nests too deep')
        if isinstance(node, ast.Name) and node.id in self.assignments:
            values = self.assignments[node.id]
            paths = [self.share_path(v, depth + 1) for v in values]
            if len(values) > 1 and any(paths):
                raise LaunchFileError(f'{self.where(node)}: path variable {node.id} is '
                                      'assigned more than once; keep one assignment')
            return paths[0]
        if not isinstance(node, ast.Call):
            return None
        name = _call_name(node.func)
        if name == 'get_package_share_directory':
            return (_literal(node.args[0] if node.args else None, 'the package',
                             self.where(node)), ())
        if name == 'LaunchConfiguration':
            declared = self.declared_arguments().get(
                _literal(node.args[0] if node.args else None, 'the name', self.where(node)))
            default = declared is not None and _keyword(declared, 'default_value')
            return self.share_path(default, depth + 1) if default else None
        if name == 'os.path.join' and node.args:
            base = self.share_path(node.args[0], depth + 1)
            if base is None:
                return None
            rest = tuple(_literal(a, 'every path part after the share directory',
                                  self.where(node)) for a in node.args[1:])
            return base[0], base[1] + rest
        return None

    def share_paths(self) -> List[Tuple[ast.AST, Tuple[str, Tuple[str, ...]]]]:
        found = []
        for call in self.calls_to('os.path.join'):
            path = self.share_path(call)
            if path is not None:
                found.append((call, path))
        return found


def launch_files() -> List[Tuple[str, Path]]:
    return sorted((pkg, path) for pkg in PACKAGES
                  for path in (ROOT / 'src' / pkg / 'launch').glob('*.launch.py'))


def installed(package: str, parts: Tuple[str, ...]) -> Path:
    return INSTALL / package / 'share' / package / Path(*parts)


def declared_parameters(package: str, executable: str) -> Set[str]:
    """Return the parameter names our executable declares (read from its sources)."""
    names = set(COMMON_PARAMETERS)
    for source in PARAMETER_SOURCES[(package, executable)]:
        tree = ast.parse((ROOT / source).read_text(encoding='utf-8'))
        aliases = {'declare_parameter'}
        for node in ast.walk(tree):
            if isinstance(node, ast.Assign) and isinstance(node.value, ast.Attribute) \
                    and node.value.attr == 'declare_parameter':
                aliases.update(t.id for t in node.targets if isinstance(t, ast.Name))
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and _call_name(node.func).split('.')[-1] in aliases \
                    and node.args and isinstance(node.args[0], ast.Constant):
                names.add(node.args[0].value)
            if isinstance(node, ast.Assign) and isinstance(node.value, ast.Dict) and any(
                    isinstance(t, ast.Name) and t.id == 'PARAMETERS' for t in node.targets):
                names.update(k.value for k in node.value.keys if isinstance(k, ast.Constant))
            if isinstance(node, ast.ClassDef) and any(
                    'dataclass' in ast.dump(d) for d in node.decorator_list):
                names.update(s.target.id for s in node.body
                             if isinstance(s, ast.AnnAssign) and isinstance(s.target, ast.Name))
    return names


def node_actions(launch: LaunchFile) -> List[Tuple[ast.Call, str, str, str]]:
    """Return (call, package, executable, node name) of every Node action."""
    nodes = []
    for call in launch.calls_to('Node'):
        where = launch.where(call)
        nodes.append((call, _literal(_keyword(call, 'package'), 'package', where),
                      _literal(_keyword(call, 'executable'), 'executable', where),
                      _literal(_keyword(call, 'name'), 'name (give every node one)', where)))
    return nodes


def check_launch_file(package: str, path: Path) -> None:
    """Raise AssertionError naming the first problem of one launch file."""
    launch = LaunchFile(path)
    assert 'generate_launch_description' in launch.functions(), \
        f'{launch.name}: no generate_launch_description()'
    assert installed(package, ('launch', path.name)).resolve() == (
        ROOT / 'src' / package / 'launch' / path.name).resolve(), \
        f'{launch.name} is not installed to share/{package}/launch: data_files in setup.py, ' \
        'then scripts/bootstrap'

    declared = launch.declared_arguments()
    used = launch.used_arguments()
    for name, node in used.items():
        assert name in declared, f'{launch.where(node)}: LaunchConfiguration({name!r}) has ' \
                                 'no DeclareLaunchArgument'
    for name, call in declared.items():
        assert _keyword(call, 'default_value') is not None, \
            f'{launch.where(call)}: argument {name!r} has no default_value'
        assert name in used, f'{launch.where(call)}: argument {name!r} is declared, never used'

    for call, (pkg, parts) in launch.share_paths():
        assert pkg in PACKAGES, f'{launch.where(call)}: a file of package {pkg!r}, not ours'
        target = installed(pkg, parts)
        assert target.is_file(), f'{launch.where(call)}: {target.relative_to(ROOT)} does not ' \
                                 'exist (data_files in setup.py, then scripts/bootstrap)'
        assert target.resolve().is_relative_to(ROOT) and not target.resolve(
        ).is_relative_to(INSTALL), f'{launch.where(call)}: {target} is not a repository file'

    for call, pkg, exe, node_name in node_actions(launch):
        where = launch.where(call)
        if pkg in PACKAGES:
            binary = INSTALL / pkg / 'lib' / pkg / exe
            assert binary.is_file() and os.access(binary, os.X_OK), \
                f'{where}: no executable {exe!r} in package {pkg!r} ({binary} missing)'
            known: Optional[Set[str]] = declared_parameters(pkg, exe)
        else:
            assert (pkg, exe) in EXTERNAL_EXECUTABLES, \
                f'{where}: {pkg}/{exe} is neither ours nor a listed external executable'
            known = EXTERNAL_EXECUTABLES[(pkg, exe)]
        params = _keyword(call, 'parameters')
        if params is None:
            continue
        assert isinstance(params, ast.List), f'{where}: parameters must be a list literal'
        for item in params.elts:
            if isinstance(item, ast.Dict):
                for key in item.keys:
                    name = _literal(key, 'a parameter name', where)
                    assert known is None or name in known, \
                        f'{where}: node {node_name!r} ({pkg} {exe}) has no parameter {name!r}'
                continue
            file = launch.share_path(item)
            assert file is not None, f'{where}: a parameters entry that is neither a dict ' \
                                     'nor a share/<pkg> path'
            data = yaml.safe_load(installed(*file).read_text(encoding='utf-8'))
            assert node_name in data, f'{where}: {"/".join(file[1])} has no {node_name!r} ' \
                                      f'key (its keys: {sorted(data)})'
            for name in data[node_name]['ros__parameters']:
                assert known is None or name in known, \
                    f'{where}: {"/".join(file[1])} sets {name!r}, which {node_name!r} lacks'

    for call in launch.calls_to('ParameterValue', '_arg'):
        kind = _keyword(call, 'value_type') or (call.args[1] if len(call.args) > 1 else None)
        assert not isinstance(kind, ast.Subscript), \
            f'{launch.where(call)}: a launch argument coerced to {ast.unparse(kind)} refuses ' \
            'integers such as [1, 0]; pass it as str (the node parses the list)'

    for call in launch.calls_to('ExecuteProcess'):
        cmd = _keyword(call, 'cmd')
        assert isinstance(cmd, ast.List), f'{launch.where(call)}: cmd must be a list literal'
        words = [_literal(w, 'every cmd word', launch.where(call)) for w in cmd.elts]
        assert words[0] in EXTERNAL_COMMANDS, f'{launch.where(call)}: runs {words[0]!r}'
        if words[1:3] == ['topic', 'pub']:
            msg_type = next(w for w in words if w.count('/') == 2 and '/msg/' in w)
            pkg_name, _, type_name = msg_type.split('/')
            module = __import__(f'{pkg_name}.msg', fromlist=[type_name])
            assert hasattr(module, type_name), f'{launch.where(call)}: no type {msg_type}'


# -- tests --------------------------------------------------------------------------------------

def test_every_expected_launch_file_exists():
    present = {pkg: {p.name for _, p in launch_files() if _ == pkg} for pkg in PACKAGES}
    for pkg, names in EXPECTED_LAUNCH_FILES.items():
        assert names <= present[pkg], f'src/{pkg}/launch lacks {sorted(names - present[pkg])}'


@pytest.mark.parametrize('package, path', launch_files(),
                         ids=[p.name for _, p in launch_files()])
def test_launch_file_names_only_real_executables_files_and_arguments(package, path):
    check_launch_file(package, path)


@pytest.mark.parametrize('package, name, old, new, expected', [
    ('turtlebot_sim', 'sim_policy.launch.py', "executable='policy'", "executable='polcy'",
     "no executable 'polcy'"),
    ('turtlebot_sim', 'sim_policy.launch.py', "_arg('world', str)", "_arg('wrld', str)",
     "LaunchConfiguration('wrld') has no DeclareLaunchArgument"),
    ('turtlebot_sim', 'sim_policy.launch.py', "'urdf', 'burger.urdf'",
     "'urdf', 'burgr.urdf'", 'urdf/burgr.urdf does not exist'),
    ('logo_agent', 'policy_robot.launch.py', "'config', 'policy.yaml'",
     "'config', 'learner.yaml'", "has no 'policy' key"),
    ('logo_agent', 'learner_sims.launch.py', "'ros_mode': 'lockstep'", "'mode': 'lockstep'",
     "has no parameter 'mode'"),
    ('logo_agent', 'cmd_vel_mux.launch.py', "package='twist_mux'", "package='twist_mx'",
     'neither ours nor a listed external executable'),
    ('logo_agent', 'policy_robot.launch.py', "_arg('waypoints', str)",
     "_arg('waypoints', List[float])", 'refuses integers such as [1, 0]'),
    ('turtlebot_sim', 'sim_policy.launch.py', "_arg('waypoints', str)",
     "_arg('waypoints', List[float])", 'refuses integers such as [1, 0]'),
    ('demo_recorder', 'record.launch.py', "LaunchConfiguration('storage')",
     "LaunchConfiguration('storge')", "LaunchConfiguration('storge') has no DeclareLaunch"),
])
def test_the_checker_finds_planted_mistakes(tmp_path, package, name, old, new, expected):
    # A copy of the launch file with one mistake planted, checked as the real one would be.
    text = (ROOT / 'src' / package / 'launch' / name).read_text(encoding='utf-8')
    assert old in text, f'{old!r} is not in {name}: update this test'
    planted = tmp_path / name
    planted.write_text(text.replace(old, new, 1), encoding='utf-8')
    with pytest.raises(AssertionError, match=re.escape(expected)):
        check_launch_file(package, planted)


def _mux_inputs() -> Dict[str, dict]:
    cfg = yaml.safe_load((ROOT / 'config' / 'twist_mux.yaml').read_text(encoding='utf-8'))
    return cfg['twist_mux']['ros__parameters']


def test_twist_mux_lets_zeros_through_when_the_policy_falls_silent():
    # twist_mux forwards the highest-priority input heard within its timeout (priorities
    # compared strictly, from 0) and sends nothing of its own: the robot, which holds its
    # last command, stops only because the lowest-priority input publishes zeros.
    params = _mux_inputs()
    assert params['use_stamped'] is True, 'set use_stamped explicitly (Jazzy: TwistStamped)'
    assert 'locks' not in params, 'a lock would mask the zero publisher as well'
    topics = params['topics']
    teleop, policy, idle = topics['teleop'], topics['policy'], topics['idle']
    assert teleop['priority'] > policy['priority'] > idle['priority'] >= 1
    assert all(t['timeout'] > 0 for t in topics.values())

    policy_yaml = yaml.safe_load((ROOT / 'config' / 'policy.yaml').read_text(encoding='utf-8'))
    control_period = 1.0 / policy_yaml['policy']['ros__parameters']['control_rate']
    assert control_period < policy['timeout'], 'the policy would time out between commands'

    mux = LaunchFile(ROOT / 'src' / 'logo_agent' / 'launch' / 'cmd_vel_mux.launch.py')
    (node, *_), = [n for n in node_actions(mux) if n[1:3] == ('twist_mux', 'twist_mux')]
    assert ast.literal_eval(_keyword(node, 'remappings')) == [('cmd_vel_out', 'cmd_vel')]
    (pub,) = mux.calls_to('ExecuteProcess')
    words = ast.literal_eval(_keyword(pub, 'cmd'))
    msg_index = words.index('geometry_msgs/msg/TwistStamped')
    assert words[:3] == ['ros2', 'topic', 'pub'] and words[msg_index - 1] == idle['topic']
    assert 1.0 / float(words[words.index('--rate') + 1]) < idle['timeout']
    body = yaml.safe_load(words[msg_index + 1])
    assert body == {'header': 'auto'}, 'the idle input must publish an all-zero twist'

    # With the mux the policy drives on its input and sends its final zero to the robot's
    # cmd_vel itself, both chosen by parameter: a remap of cmd_vel would rewrite both.
    robot = LaunchFile(ROOT / 'src' / 'logo_agent' / 'launch' / 'policy_robot.launch.py')
    assert not [c for c in robot.calls_to('Node') if _keyword(c, 'remappings') is not None], \
        'policy_robot.launch.py: choose the policy topics by parameter, not by remapping'
    routes = {tuple(a.value for a in c.args[1:3]) for c in robot.calls_to('policy_node')}
    assert routes == {('cmd_vel', ''), (policy['topic'], 'cmd_vel')}, routes
    mux_runs = [w for w in _doc_commands(ROOT / 'docs' / 'DEPLOY.md')
                if w[:4] == ['ros2', 'run', 'logo_agent', 'policy']
                and policy['topic'] in ' '.join(w)]
    assert mux_runs, 'DEPLOY.md: no policy command for the twist_mux setup'
    for words in mux_runs:
        assert '-r' not in words and '--remap' not in words, f'DEPLOY.md remaps: {words}'
        assert {f'cmd_vel_topic:={policy["topic"]}', 'robot_cmd_vel_topic:=cmd_vel'} <= set(
            words), f'DEPLOY.md: the mux setup needs both topic parameters: {words}'


def _manifest(package: str):
    return parse_package(str(ROOT / 'src' / package / 'package.xml'))


@pytest.mark.parametrize('package', PACKAGES)
def test_manifest_names_only_rosdep_keys_and_never_torch(package):
    manifest = _manifest(package)
    assert manifest.package_format == 3
    deps = (manifest.build_depends + manifest.buildtool_depends + manifest.exec_depends
            + manifest.build_export_depends + manifest.test_depends + manifest.doc_depends)
    for dep in deps:
        assert dep.name in ROSDEP_KEYS or dep.name in PACKAGES, \
            f'{package}/package.xml: {dep.name!r} is not a checked rosdep key nor ours'
        assert 'torch' not in dep.name, f'{package}/package.xml: rosdep would install torch'


def _dependencies(package: str) -> Set[str]:
    """Return every key `rosdep install --from-paths` resolves for a package (all types)."""
    manifest = _manifest(package)
    manifest.evaluate_conditions(ROS_ENVIRONMENT)
    deps = (manifest.build_depends + manifest.buildtool_depends + manifest.exec_depends
            + manifest.build_export_depends + manifest.buildtool_export_depends
            + manifest.test_depends + manifest.doc_depends)
    return {d.name for d in deps if d.evaluated_condition is not False}


def robot_packages() -> Set[str]:
    """Return the workspace packages a robot needs: logo_agent and what it depends on."""
    needed, todo = set(), ['logo_agent']
    while todo:
        package = todo.pop()
        if package not in needed:
            needed.add(package)
            todo += [d for d in _dependencies(package) if d in PACKAGES]
    return needed


def test_a_robot_rosdep_install_pulls_only_rclpy_messages_numpy_and_yaml():
    keys = {k for p in robot_packages() for k in _dependencies(p) if k not in PACKAGES}
    extra = {k for k in keys if k not in ROBOT_ROS_KEYS | ROBOT_SYSTEM_KEYS
             and not k.endswith('_msgs')}
    assert not extra, (f'a robot install ({sorted(robot_packages())}) would pull '
                       f'{sorted(extra)}: keep training and simulation dependencies out of '
                       'the robot packages')


def test_deploy_copies_and_builds_exactly_the_robot_packages():
    text = (ROOT / 'docs' / 'DEPLOY.md').read_text(encoding='utf-8')
    commands = [shlex.split(line.strip().split(' #')[0]) for line in text.splitlines()
                if line.startswith('    rsync ') or line.startswith('    colcon build ')]
    rsync = [w for w in commands if w[0] == 'rsync']
    build = [w for w in commands if w[0] == 'colcon']
    assert len(rsync) == 1 and len(build) == 1, commands
    copied = {w.split('/', 1)[1] for w in rsync[0] if w.startswith('src/')}
    assert copied == robot_packages(), f'DEPLOY.md copies {sorted(copied)}'
    assert set(build[0][build[0].index('--packages-select') + 1:]) == robot_packages()


def test_the_policy_node_imports_only_what_the_robot_manifests_install():
    # On a robot only logo_agent and demo_recorder are built and rosdep installs their
    # exec_depends: that must cover every module the policy node imports to drive.
    code = ('import sys\n'
            'from logo_agent.nodes.policy_node import default_checkpoint\n'
            'from logo_agent.core.inference import NumpyPolicy\n'
            "NumpyPolicy.load(default_checkpoint('waypoint'))\n"
            "print(' '.join(sorted({m.split('.')[0] for m in sys.modules})))\n")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    provided = robot_packages() | RCLPY_BRINGS | {'cython_runtime'}
    for package in robot_packages():
        for dep in _manifest(package).exec_depends:
            provided.add(ROSDEP_MODULES.get(dep.name, dep.name))
    third_party = {m for m in out.stdout.split() if not m.startswith('_')
                   and m not in sys.stdlib_module_names}
    assert third_party <= provided, \
        f'the policy node imports {sorted(third_party - provided)}, which no manifest installs'


def _doc_commands(path: Path) -> List[List[str]]:
    """Return the ``ros2`` commands (as words) of a Markdown file's indented code blocks."""
    return [words for words in doc_commands(path) if words[:1] == ['ros2']]


def test_deploy_doc_names_only_real_parameters_and_launch_arguments():
    checked = 0
    for words in _doc_commands(ROOT / 'docs' / 'DEPLOY.md'):
        command = ' '.join(words[:4])
        if words[1] == 'run' and tuple(words[2:4]) in PARAMETER_SOURCES:
            known = declared_parameters(words[2], words[3])
            for flag, value in zip(words, words[1:]):
                if flag == '-p':
                    name = value.split(':=')[0]
                    assert name in known, f'DEPLOY.md: {command} has no parameter {name!r}'
                    checked += 1
        elif words[1] == 'launch' and words[2] in PACKAGES:
            path = ROOT / 'src' / words[2] / 'launch' / words[3]
            assert path.is_file(), f'DEPLOY.md: no launch file {words[2]}/{words[3]}'
            declared = LaunchFile(path).declared_arguments()
            for word in words[4:]:
                if ':=' in word:
                    name = word.split(':=')[0]
                    assert name in declared, f'DEPLOY.md: {command} has no argument {name!r}'
                    checked += 1
    assert checked >= 10, 'DEPLOY.md: fewer commands than expected were found'
