"""N copies of an env stepped together: in this process, or spread over worker processes.

Both kinds take one action per env and give back a :class:`Step`; an env whose episode ended
(terminated or truncated) is reset at once, and the step keeps both observations apart:
``obs`` is what the step returned (the final observation of the ended episode, what GAE
bootstraps from on truncation), ``next_obs`` is where the env's next step starts (the reset
observation). ``infos`` holds the ``info`` of the ended episodes only (by env index).

- :class:`InProcessEnvs`: the envs live in this process. Envs that step in two halves
  (:func:`split_step_env`, the robot envs) get every command before any reply is awaited, so
  robots in other processes (ROS sim nodes, real robots) move at the same time. The robots
  of PyBullet envs share one physics world (``BulletSim(physics_host=...)``): one physics
  step moves them all, each exactly as alone (bit for bit), for about 20% less physics.
- :class:`SubprocessEnvs`: the envs are cut into ``workers + 1`` contiguous shares, one
  stepped in this process and one by each of ``workers`` worker processes, all at the same
  time. For simulators in this process (MuJoCo, PyBullet, kinematic) whose step costs more
  than a pipe round trip.

Env ``i`` is made ``i``-th with the same id and kwargs, reset with seed ``seed + i`` and
stepped with the same actions in either kind: the steps are identical (tested bit for bit).

Worker processes come from a fork server (:func:`worker_context`): no fork of a process
that runs threads (torch, rclpy). They ignore SIGINT (Ctrl-C reaches the whole process
group: the parent shuts them down), exit when the parent's end of their pipe closes (the
parent died or closed them), and a worker that dies raises :class:`EnvWorkerError` in the
parent (one line naming the env) instead of a hang.
"""
import logging
import multiprocessing
from multiprocessing.connection import Connection
import signal
import time
from typing import Any, Callable, Dict, List, NamedTuple, Optional, Sequence

import gymnasium
from gymnasium import Wrapper
from gymnasium.wrappers import OrderEnforcing, PassiveEnvChecker
from logo_agent.core.config import ConfigError
from logo_agent.envs import register_all
from logo_agent.envs.backend import Lockstep, SimBackend
import numpy as np

LOG = logging.getLogger(__name__)

#: Seconds a closing worker gets before it is terminated.
CLOSE_TIMEOUT = 5.0


class EnvWorkerError(RuntimeError):
    """An env worker process died or its env raised (one-line message naming the env)."""


def make_env(env_id: str, kwargs: Optional[Dict[str, Any]] = None):
    """``gymnasium.make(env_id, **kwargs)`` with this package's envs registered.

    An id gymnasium cannot make raises :class:`ConfigError` naming ``env.id``.
    """
    register_all()
    try:
        return gymnasium.make(env_id, **(kwargs or {}))
    except gymnasium.error.Error as exc:
        raise ConfigError(f'env.id: cannot make {env_id!r}: {exc}') from None


def check_env_id(env_id: str) -> None:
    """Raise :class:`ConfigError` (naming ``env.id``) unless ``env_id`` is registered."""
    register_all()
    try:
        gymnasium.spec(env_id)
    except gymnasium.error.Error as exc:
        raise ConfigError(f'env.id: cannot make {env_id!r}: {exc}') from None


def uses_ros(env_id: str, kwargs: Optional[Dict[str, Any]] = None) -> bool:
    """Return whether ``env_id`` (with ``kwargs``) is a robot env on the ROS backend."""
    register_all()
    try:
        spec = gymnasium.spec(env_id)
    except gymnasium.error.Error:
        return False
    merged = dict(spec.kwargs or {}, **(kwargs or {}))
    return merged.get('backend') == 'ros'


def split_step_env(env: Any) -> Optional[Any]:
    """Return the env under ``env`` that steps in two halves, or None.

    Two halves: ``send_action(a)`` hands the command over and returns at once,
    ``finish_step()`` waits for the outcome and returns what ``step(a)`` would. Only the
    wrappers ``gymnasium.make`` adds on its own (OrderEnforcing, PassiveEnvChecker: neither
    changes a step's result) may sit above it; under any other wrapper (TimeLimit, say) the
    env keeps its plain ``step``.
    """
    while isinstance(env, Wrapper):
        if type(env) not in (OrderEnforcing, PassiveEnvChecker):
            return None
        env = env.env
    if callable(getattr(env, 'send_action', None)) and callable(getattr(env, 'finish_step',
                                                                        None)):
        return env
    return None


class EnvSpec(NamedTuple):
    """What the trainer needs to know of an env without holding one."""

    observation_space: Any
    action_space: Any
    #: The robot envs' (v, omega) table, else None.
    action_table: Optional[np.ndarray]
    #: The robot envs' observation names, else None.
    observation_names: Optional[List[str]]
    #: The robot envs' task geometry (``TaskConfig.frame``), else None.
    task_frame: Optional[Dict[str, Any]] = None

    @classmethod
    def of(cls, env: Any) -> 'EnvSpec':
        unwrapped = env.unwrapped
        names = getattr(unwrapped, 'observation_names', None)
        table = getattr(unwrapped, 'action_table', None)
        task = getattr(unwrapped, 'task', None)
        return cls(env.observation_space, env.action_space,
                   None if table is None else np.asarray(table),
                   None if names is None else [str(n) for n in names],
                   None if task is None else task.config.frame)


class Step(NamedTuple):
    """One step of every env (see the module docstring)."""

    obs: np.ndarray            # (n, ...) the step's observations (final ones where ended)
    reward: np.ndarray         # (n,) float64
    terminated: np.ndarray     # (n,) bool
    truncated: np.ndarray      # (n,) bool
    infos: Dict[int, Dict[str, Any]]   # env index -> info, for the envs whose episode ended
    next_obs: np.ndarray       # (n, ...) where each env's next step starts


def _env_action(action: Any, discrete: bool) -> Any:
    return int(action) if discrete else action


def _physics_host(env: Any) -> Optional[Any]:
    """Return the BulletSim under a robot env that steps in two halves, or None."""
    backend = getattr(split_step_env(env), 'backend', None)
    sim = getattr(backend, 'sim', None)
    if isinstance(backend, SimBackend) and callable(getattr(sim, 'step_together', None)):
        return sim
    return None


def _joining(kwargs: Optional[Dict[str, Any]], host: Any) -> Dict[str, Any]:
    """``kwargs`` for an env whose BulletSim joins ``host``'s PyBullet world."""
    joined = dict(kwargs or {})
    joined['backend_kwargs'] = dict(joined.get('backend_kwargs') or {}, physics_host=host)
    return joined


class InProcessEnvs:
    """``num_envs`` envs in this process (see the module docstring).

    ``split[i]`` is the env under ``envs[i]`` that gets the two halves, or None (plain
    step). Two envs on the same robot (the same ROS namespace) keep the plain step: their
    commands must not overlap. ``concurrent=False`` steps every env in turn with its plain
    ``step`` (the reference the concurrent stepping is tested and benchmarked against).
    """

    def __init__(self, env_id: str, kwargs: Optional[Dict[str, Any]], num_envs: int,
                 concurrent: bool = True) -> None:
        self.envs: List[Any] = []
        host = None
        try:
            for _ in range(num_envs):
                self.envs.append(make_env(env_id, kwargs if host is None
                                          else _joining(kwargs, host)))
                if len(self.envs) == 1 and concurrent and num_envs > 1:
                    host = _physics_host(self.envs[0])
        except BaseException:
            self.close()
            raise
        self.spec = EnvSpec.of(self.envs[0])
        self.discrete = hasattr(self.spec.action_space, 'n')
        self.split: List[Optional[Any]] = [
            split_step_env(env) if concurrent else None for env in self.envs]
        robots = [getattr(getattr(inner, 'backend', None), 'namespace', None)
                  for inner in self.split]
        for i, robot in enumerate(robots):
            if robot is not None and robots.count(robot) > 1:
                self.split[i] = None
        #: Whether the envs' robots share one PyBullet world (see the module docstring).
        self.shared_physics = host is not None
        if host is not None:
            backends = [inner.backend for inner in self.split]
            lockstep = Lockstep([b.sim for b in backends])
            for i, backend in enumerate(backends):
                backend.join(lockstep, i)

    @property
    def num_envs(self) -> int:
        return len(self.envs)

    def reset(self, seeds: Sequence[int]) -> np.ndarray:
        """Reset env ``i`` with ``seeds[i]`` (its action space too); return the observations."""
        obs = np.stack([env.reset(seed=int(s))[0] for env, s in zip(self.envs, seeds)])
        for env, s in zip(self.envs, seeds):
            env.action_space.seed(int(s))
        return obs

    def step(self, actions: Sequence[Any]) -> Step:
        """Step env ``i`` with ``actions[i]``; reset the envs whose episode ended."""
        acts = self._send(actions)
        n = len(self.envs)
        obs, nxt = [], []
        reward = np.zeros(n)
        term, trunc = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        infos: Dict[int, Dict[str, Any]] = {}
        for i, env in enumerate(self.envs):
            split = self.split[i]
            o, r, te, tr, info = split.finish_step() if split is not None else env.step(acts[i])
            reward[i], term[i], trunc[i] = r, te, tr
            obs.append(o)
            if te or tr:
                infos[i] = info
                o, _ = env.reset()
            nxt.append(o)
        return Step(np.stack(obs), reward, term, trunc, infos, np.stack(nxt))

    def step_without_reset(self, actions: Sequence[Any]) -> List[tuple]:
        """Step env ``i`` with ``actions[i]`` as :meth:`step` does, but reset none.

        Returns each env's ``(obs, reward, terminated, truncated, info)``; the caller resets
        an env whose episode ended before stepping it again (with a seed of its choice).
        """
        acts = self._send(actions)
        return [split.finish_step() if split is not None else env.step(a)
                for env, split, a in zip(self.envs, self.split, acts)]

    def _send(self, actions: Sequence[Any]) -> List[Any]:
        """Hand every split env its action; return the env actions (for the plain steps).

        Every robot gets its command before any reply is awaited: they move together.
        """
        acts = [_env_action(a, self.discrete) for a in actions]
        for split, a in zip(self.split, acts):
            if split is not None:
                split.send_action(a)
        return acts

    def close(self) -> None:
        for env in self.envs:
            env.close()


def worker_context(preload: Sequence[str] = ()) -> Any:
    """Return the multiprocessing context workers start from: a fork server.

    The server is one fresh interpreter started on first use that imports ``preload`` (and
    this module) once; each worker is a fork of it, so workers start fast and never fork a
    process that runs threads. Only the first call's ``preload`` counts.
    """
    ctx = multiprocessing.get_context('forkserver')
    ctx.set_forkserver_preload(['logo_agent.envs.vector', *preload])
    return ctx


def ignore_interrupts() -> None:
    """Ctrl-C goes to the whole process group: a worker leaves it to its parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def serve(conn: Connection, open_resource: Callable[[], Any],
          handlers: Dict[str, Callable[[Any, Any], Any]], hello: Callable[[Any], Any]) -> None:
    """Run a worker's command loop on ``conn`` (the one loop every worker process runs).

    ``open_resource()`` makes what the worker holds (envs, an env); ``('ok', hello(it))`` is
    sent once it exists. Each message ``(command, arg)`` whose command has a handler is
    answered ``('ok', handler(it, arg))``; any other command ends the loop. An exception is
    sent as ``('error', ConfigError or one line)`` for the parent to raise; a closed pipe
    just ends the worker. The resource is closed on the way out, whatever happened.
    """
    ignore_interrupts()
    resource = None
    try:
        resource = open_resource()
        conn.send(('ok', hello(resource)))
        while True:
            command, arg = conn.recv()
            handler = handlers.get(command)
            if handler is None:
                break
            conn.send(('ok', handler(resource, arg)))
    except (EOFError, BrokenPipeError, ConnectionResetError):
        pass  # the parent is gone or closed us
    except Exception as exc:  # noqa: BLE001 - reported to the parent, which raises it
        try:
            conn.send(('error', exc if isinstance(exc, ConfigError) else one_line(exc)))
        except Exception:  # noqa: BLE001 - the parent is gone
            pass
    finally:
        if resource is not None:
            try:
                resource.close()
            except Exception:  # noqa: BLE001 - exiting anyway
                pass
        conn.close()


def _env_worker(conn: Connection, env_id: str, kwargs: Optional[Dict[str, Any]], count: int,
                handlers: Dict[str, Callable[[Any, Any], Any]]) -> None:
    """Run a worker: make ``count`` envs, then serve reset / step / ``handlers`` / close."""
    serve(conn, lambda: InProcessEnvs(env_id, kwargs, count),
          {'step': lambda envs, actions: envs.step(actions),
           'reset': lambda envs, seeds: envs.reset(seeds), **handlers},
          hello=lambda envs: envs.spec)


def one_line(exc: BaseException) -> str:
    """``Type: first line of the message`` of an exception."""
    text = str(exc).strip()
    return f'{type(exc).__name__}: {text.splitlines()[0]}' if text else type(exc).__name__


def receive(conn: Connection, process: Any, what: str) -> Any:
    """Return the next ``('ok', value)`` reply of ``process``; raise on an error or death.

    ``what`` names the worker in the one-line :class:`EnvWorkerError`. A ConfigError the
    worker met (a bad env id or kwargs) is raised as such.
    """
    while not conn.poll(1.0):
        if not process.is_alive():
            break
    try:
        status, value = conn.recv()
    except (EOFError, ConnectionResetError, OSError):
        process.join(1.0)
        raise EnvWorkerError(f'{what} died (exit code {process.exitcode})') from None
    if status == 'ok':
        return value
    if isinstance(value, ConfigError):
        raise value
    raise EnvWorkerError(f'{what}: {value}')


def stop_workers(conns: Sequence[Connection], processes: Sequence[Any]) -> None:
    """Ask workers to exit (a ``close`` message each), then terminate the ones that do not."""
    for conn in conns:
        try:
            conn.send(('close', None))
        except (OSError, ValueError):
            pass  # already gone
    deadline = time.monotonic() + CLOSE_TIMEOUT
    for process in processes:
        process.join(max(0.0, deadline - time.monotonic()))
    for process in processes:
        if process.is_alive():
            LOG.warning('%s did not exit in %g s: terminating it', process.name,
                        CLOSE_TIMEOUT)
            process.terminate()
            process.join(CLOSE_TIMEOUT)
        if process.is_alive():
            process.kill()
            process.join()
    for conn in conns:
        conn.close()


class SubprocessEnvs:
    """``num_envs`` envs over this process and ``workers`` worker processes.

    The envs are cut into ``workers + 1`` contiguous shares: the first is stepped here
    (while the workers step theirs, instead of waiting idle), share ``w + 1`` by worker
    ``w``. ``context``: a multiprocessing context (default :func:`worker_context`).
    """

    def __init__(self, env_id: str, kwargs: Optional[Dict[str, Any]], num_envs: int,
                 workers: int, context: Any = None,
                 handlers: Optional[Dict[str, Callable[[Any, Any], Any]]] = None) -> None:
        if not 1 <= workers <= num_envs:
            raise ValueError(f'workers must be in 1..{num_envs} (the env count), got '
                             f'{workers}')
        ctx = context or worker_context()
        self.env_id = env_id
        #: Further commands: ``name -> fn(envs, arg)``, run on each share's InProcessEnvs
        #: (module-level functions: they reach the workers by reference).
        self.handlers = dict(handlers or {})
        self.bounds = [p * num_envs // (workers + 1) for p in range(workers + 2)]
        self.conns: List[Connection] = []
        self.processes: List[Any] = []
        self.local: Optional[InProcessEnvs] = None
        self._broken = False
        try:
            for w in range(workers):
                parent, child = ctx.Pipe()
                count = self.bounds[w + 2] - self.bounds[w + 1]
                proc = ctx.Process(target=_env_worker,
                                   args=(child, env_id, kwargs, count, self.handlers),
                                   name=f'env-worker-{w}', daemon=True)
                proc.start()
                child.close()  # the worker holds the only other end: its death is our EOF
                self.conns.append(parent)
                self.processes.append(proc)
            if self.bounds[1] > 0:  # made while the workers make theirs
                self.local = InProcessEnvs(env_id, kwargs, self.bounds[1])
            specs = [self._receive(w) for w in range(workers)]
        except BaseException:
            self.close()
            raise
        self.spec: EnvSpec = self.local.spec if self.local is not None else specs[0]
        self.discrete = hasattr(self.spec.action_space, 'n')
        self.pids = [p.pid for p in self.processes]

    @property
    def num_envs(self) -> int:
        return self.bounds[-1]

    def _what(self, w: int) -> str:
        lo, hi = self.bounds[w + 1], self.bounds[w + 2] - 1
        envs = f'env {lo}' if lo == hi else f'envs {lo}-{hi}'
        return f'{self.env_id}: env worker {w} ({envs}, pid {self.processes[w].pid})'

    def _receive(self, w: int) -> Any:
        try:
            return receive(self.conns[w], self.processes[w], self._what(w))
        except BaseException:
            self._broken = True
            raise

    def _call(self, command: str, args: Sequence[Any]) -> List[Any]:
        """Send share ``w + 1`` of ``args`` to worker ``w``, run share 0 here; the results."""
        if self._broken:
            raise EnvWorkerError(f'{self.env_id}: the env workers were closed after an error')
        try:
            for w, conn in enumerate(self.conns):
                conn.send((command, args[w + 1]))
        except (OSError, ValueError):
            self._broken = True
            self.processes[w].join(1.0)
            raise EnvWorkerError(f'{self._what(w)} died (exit code '
                                 f'{self.processes[w].exitcode})') from None
        try:
            if self.local is None:
                here = []
            elif command in self.handlers:
                here = [self.handlers[command](self.local, args[0])]
            else:
                here = [getattr(self.local, command)(args[0])]
        except BaseException:
            self._broken = True  # the workers' replies are never read: out of step
            raise
        return here + [self._receive(w) for w in range(len(self.conns))]

    def call_shares(self, command: str, args: Sequence[Any]) -> List[Any]:
        """Run handler ``command`` on every share at once, ``args[p]`` for share ``p``.

        Returns the results in share order (share 0's only when it is in this process).
        """
        if command not in self.handlers:
            raise ValueError(f'no handler for {command!r}: pass it in handlers')
        return self._call(command, args)

    def _shares(self, values: Sequence[Any]) -> List[Any]:
        return [values[self.bounds[p]:self.bounds[p + 1]] for p in range(len(self.bounds) - 1)]

    def reset(self, seeds: Sequence[int]) -> np.ndarray:
        """Reset env ``i`` with ``seeds[i]`` (its action space too); return the observations."""
        return np.concatenate(self._call('reset', self._shares([int(s) for s in seeds])))

    def step(self, actions: Sequence[Any]) -> Step:
        """Step env ``i`` with ``actions[i]``; reset the envs whose episode ended."""
        parts: List[Step] = self._call('step', self._shares(np.asarray(actions)))
        starts = self.bounds[:-1] if self.local is not None else self.bounds[1:-1]
        infos: Dict[int, Dict[str, Any]] = {}
        for start, part in zip(starts, parts):
            infos.update({start + i: info for i, info in part.infos.items()})
        return Step(*(np.concatenate([getattr(p, f) for p in parts])
                      for f in ('obs', 'reward', 'terminated', 'truncated')),
                    infos, np.concatenate([p.next_obs for p in parts]))

    def close(self) -> None:
        """Close every worker (each closes its envs) and the envs here; idempotent."""
        try:
            stop_workers(self.conns, self.processes)
        finally:
            self.processes, self.conns = [], []
            if self.local is not None:
                self.local.close()
                self.local = None
