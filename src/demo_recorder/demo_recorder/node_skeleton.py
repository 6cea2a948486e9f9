"""What every node of the workspace does the same way: arguments, parameters, graph names, exit.

- ``node_args``: the node's own command line apart from ``--ros-args``; rcl's own argument
  errors as one line without its C source locations (``ros_args_error``); ``node_parser``
  for a node whose only options are its parameters.
- ``declare_parameters`` / ``coerce_parameter``: any type on the command line, coerced to the
  default's kind (``-p control_rate:=10`` is a number, ``-p waypoints:='[1, 0]'`` a list of
  numbers), a wrong one refused in one line naming the parameter (``ParameterError``).
- ``EndpointNames``: ``namespace/name`` of the node behind a graph endpoint, once discovery
  has announced it.
- ``run_node``: ``rclpy.init``, the stop signals, spin, bad input as one line on stderr with
  exit status 2, the node's last words (``on_exit``: the final zero command, the bag's
  metadata) with every stop signal held off, destroy and ``rclpy.try_shutdown``.

Every node (policy, learner, sim, record, replay, status_echo) and the tests' stand-ins for
other people's nodes run on it. It lives in demo_recorder, the package below logo_agent that
the robot installs anyway (the policy node reads its bag helpers) and that imports nothing
heavy at module level, so the simulator can use it too.
"""
import argparse
import array
import dataclasses
import logging
import re
import signal
import sys
import time
import typing
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, TypeVar

from rcl_interfaces.msg import ParameterDescriptor
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args
import yaml

_log = logging.getLogger(__name__)

# -- the command line ------------------------------------------------------------------------


def ros_args_error(error: BaseException) -> str:
    """Return rcl's argument error as one line without its source locations."""
    text = ' '.join(str(error).split())
    text = re.sub(r',? at /\S+:\d+', '', text)
    if 'Sequence should be of same type' in text:
        text += ' (write every number of a list the same way, e.g. [1.0, 2.0], not [1.0, 2])'
    return text


def node_args(prog: str, argv: Sequence[str]) -> List[str]:
    """Return ``argv[1:]`` without ROS arguments; exit 2 with one line if rcl rejects them."""
    try:
        return remove_ros_args(list(argv))[1:]
    except RuntimeError as error:  # rclpy's RCLInvalidROSArgsError, an RCLError
        sys.stderr.write(f'{prog}: {ros_args_error(error)}\n')
        raise SystemExit(2) from None


def node_parser(prog: str, what: str, params_file: str, node_name: str
                ) -> argparse.ArgumentParser:
    """Return the command line of a node whose only options are its ROS parameters."""
    return argparse.ArgumentParser(
        prog=prog, description=f'{what} Parameters via --ros-args -p name:=value or '
                               f'--params-file {params_file} (node name: {node_name}).')


def one_line(error: BaseException) -> str:
    """Return an error's message as one line (white space folded; its type if it has none)."""
    return ' '.join(str(error).split()) or type(error).__name__


def params_files(argv: Sequence[str]) -> List[str]:
    """Return the ``--params-file`` arguments of a command line."""
    return [argv[i + 1] for i, arg in enumerate(argv[:-1]) if arg == '--params-file']


# -- parameters ------------------------------------------------------------------------------


class ParameterError(ValueError):
    """A node parameter of the wrong type; the one-line message names the parameter."""


@dataclasses.dataclass(frozen=True)
class ListOf:
    """The default of a list parameter: its item type and its default items."""

    #: float (numbers; integers are taken as numbers) or str.
    item: type
    #: The items when the parameter is not given.
    default: Tuple[Any, ...] = ()


#: A list of numbers, empty unless given.
NUMBERS = ListOf(float)
#: A list of strings, empty unless given.
STRINGS = ListOf(str)


def _list_parameter(name: str, value: Any, kind: ListOf) -> List[Any]:
    if isinstance(value, str):
        # The YAML text of a list: what a launch file passes, so integers and mixed lists
        # work there too.
        try:
            value = yaml.safe_load(value) if value.strip() else []
        except yaml.YAMLError:
            pass  # reported below as not a list
        if value is None:
            return []
    if hasattr(value, 'tolist') and not isinstance(value, array.array):
        value = value.tolist()
    items = list(value) if isinstance(value, (list, tuple, array.array)) else None
    if kind.item is float:
        if items is None or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                    for v in items):
            raise ParameterError(f'parameter {name}: expected a list of numbers such as '
                                 f'[1.0, 0.5, 2.0, 0.0], got {value!r}')
        return [float(v) for v in items]
    if items is None or not all(isinstance(v, str) for v in items):
        raise ParameterError(f'parameter {name}: expected a list of strings such as '
                             f"['a', 'b'], got {value!r}")
    return items


def coerce_parameter(name: str, value: Any, default: Any) -> Any:
    """Return a ROS parameter value as its default's kind, or raise a one-line ParameterError.

    Integers pass as numbers (``-p control_rate:=10``); None (unset) gives the default, or an
    empty list for a ``ListOf`` default (ROS reads ``[]`` as unset); a list is also taken as
    its YAML text (``'[1, 0]'``).
    """
    if isinstance(default, ListOf):
        return [] if value is None else _list_parameter(name, value, default)
    if value is None:
        return default
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ParameterError(f'parameter {name}: expected true or false, got {value!r}')
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f'parameter {name}: expected a number, got {value!r}')
        return float(value)
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterError(f'parameter {name}: expected an integer, got {value!r}')
        return value
    if not isinstance(value, str):
        raise ParameterError(f'parameter {name}: expected a string, got {value!r}')
    return value


def declare_parameters(node: Node, defaults: Mapping[str, Any]) -> Dict[str, Any]:
    """Declare each parameter with any type allowed and return the values, coerced.

    ``defaults``: name -> default (bool, float, int, str or a ``ListOf``). Any type is taken
    on the command line and coerced here, so that ``-p waypoints:=[1, 2]`` or ``-p
    control_rate:=10`` work and a wrong type is one clear line.
    """
    values = {}
    for name, default in defaults.items():
        declared = default
        if isinstance(default, ListOf):  # an empty list has no ROS type: unset instead
            declared = [default.item(v) for v in default.default] or None
        descriptor = ParameterDescriptor(dynamic_typing=True)
        try:
            raw = node.declare_parameter(name, declared, descriptor).value
        except Exception as error:  # noqa: B902 - rclpy raises several types here
            raise ParameterError(f'parameter {name}: {one_line(error)}') from None
        values[name] = coerce_parameter(name, raw, default)
    return values


def dataclass_parameters(cls: Any) -> Dict[str, Any]:
    """Return the parameter defaults of a config dataclass (tuple fields: a ``ListOf``)."""
    hints = typing.get_type_hints(cls)
    defaults = {}
    for field in dataclasses.fields(cls):
        default = field.default
        if isinstance(default, tuple):
            args = [a for a in typing.get_args(hints[field.name]) if a is not Ellipsis]
            default = ListOf(args[0] if args else float, default)
        defaults[field.name] = default
    return defaults


# -- the graph -------------------------------------------------------------------------------

#: s an endpoint may stay without a discovered node name before it is reported as such (DDS
#: announces an endpoint before its participant's ROS node names, so a look in between sees
#: the rmw's placeholder name).
NAME_GRACE = 5.0
_UNKNOWN_NAMES = ('', '_NODE_NAME_UNKNOWN_')


class EndpointNames:
    """The node behind each graph endpoint, as text for a message naming both sides."""

    def __init__(self) -> None:
        #: When each endpoint (by GID) was first seen without a name [s, monotonic].
        self.unnamed_since: Dict[bytes, float] = {}

    def owner(self, info: Any, now: Optional[float] = None) -> Optional[str]:
        """Return 'namespace/name' of an endpoint's node, or None while it may still be learnt.

        An endpoint whose node has no name NAME_GRACE s after it was first seen is a node
        that is unknown (not a ROS node, say).
        """
        if info.node_name not in _UNKNOWN_NAMES:
            return f'{info.node_namespace.rstrip("/")}/{info.node_name}'
        now = time.monotonic() if now is None else now
        if now - self.unnamed_since.setdefault(bytes(info.endpoint_gid), now) < NAME_GRACE:
            return None
        return 'an endpoint whose node is unknown (not a ROS node?)'


# -- running a node --------------------------------------------------------------------------

NodeT = TypeVar('NodeT')
#: Signals that may end a node; run_node holds them all off while the node says its last words.
_ENDING = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class _StopRequest:
    """A stop signal's handler that never raises where the signal lands.

    Python runs a signal handler wherever the main thread is between two bytecodes, which
    includes rclpy's C++ code converting a message it takes (pybind11 turns an exception
    raised there into ``RuntimeError: Unable to convert call argument``, a traceback and
    exit status 1 instead of the node's stop). So the handler only notes the signal and
    wakes the executor through a guard condition; the guard's callback, which the executor
    runs as plain Python, raises KeyboardInterrupt out of spin. A signal after that one
    (a second Ctrl-C while the learner finishes its iteration) raises at once: the node is
    then waiting in Python, not spinning.
    """

    def __init__(self) -> None:
        self.signum: Optional[int] = None
        self.delivered = False
        self.guard: Any = None

    def __call__(self, signum: int, frame: Any) -> None:
        if self.delivered:
            raise KeyboardInterrupt
        self.signum = signum
        if self.guard is not None:
            self.guard.trigger()

    def attach(self, node: Any) -> bool:
        """Wake ``node``'s executor on a stop signal; True if one came while it was made."""
        if self.signum is not None:
            self.delivered = True
            return True
        self.guard = node.create_guard_condition(self.deliver)
        return False

    def deliver(self) -> None:
        self.delivered = True
        raise KeyboardInterrupt


def run_node(prog: str, make_node: Callable[[], NodeT], args: Optional[Sequence[str]] = None,
             *, spin: Callable[[NodeT], Optional[int]] = rclpy.spin,
             on_interrupt: Optional[Callable[[NodeT], Optional[int]]] = None,
             on_exit: Optional[Callable[[NodeT], None]] = None,
             stop_signals: Sequence[int] = (),
             errors: Tuple[type, ...] = (ValueError,), error_status: int = 2) -> int:
    """Run one node from ``rclpy.init`` to ``rclpy.try_shutdown``; return the exit status.

    ``make_node`` builds the node; ``spin(node)`` runs it until it is done (its return value,
    if any, is the exit status) or interrupted. Ctrl-C (and, with rclpy's handlers, SIGTERM)
    calls ``on_interrupt(node)``, which may wind the node down (the learner finishes its
    iteration) and return a status. ``errors`` raised by any of them are bad input: their
    message goes to stderr as one line, ``prog: message`` (naming the params files of the
    command line), and the status is ``error_status``. Then ``on_exit(node)``, the node's
    last words, runs with every stop signal held off (a second Ctrl-C, or the one ros2
    launch adds, must not cut the final zero short); its failure is logged, never raised.

    ``stop_signals``: signals besides SIGINT that end the node as Ctrl-C does while its ROS
    context stays up, so that ``on_exit`` can still publish (the policy node's final zero).
    Empty: rclpy's own handlers, which shut the context down on SIGINT and SIGTERM.
    """
    argv = list(sys.argv if args is None else args)
    before = {sig: signal.getsignal(sig) for sig in _ENDING}
    stop = _StopRequest() if stop_signals else None
    if stop is not None:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
        for sig in (signal.SIGINT, *stop_signals):
            signal.signal(sig, stop)
    else:
        rclpy.init(args=argv)
    node = None
    status: Optional[int] = 0
    try:
        try:
            node = make_node()
            if stop is None or not stop.attach(node):
                status = spin(node)
        except (KeyboardInterrupt, ExternalShutdownException):
            status = on_interrupt(node) if (on_interrupt and node is not None) else 0
    except errors as error:
        files = params_files(argv)
        source = f' (parameters from {", ".join(files)})' if files else ''
        sys.stderr.write(f'{prog}: {one_line(error)}{source}\n')
        status = error_status
    finally:
        for sig in _ENDING:
            signal.signal(sig, signal.SIG_IGN)
        try:
            if node is not None:
                if on_exit is not None:
                    try:
                        on_exit(node)
                    except Exception:  # noqa: BLE001 - best effort on the way out
                        _log.debug('%s: on_exit failed', prog, exc_info=True)
                node.destroy_node()
            rclpy.try_shutdown()
        finally:
            for sig, handler in before.items():
                signal.signal(sig, handler if handler is not None else signal.SIG_DFL)
    return status or 0
