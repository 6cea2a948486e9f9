"""``ros2 run logo_agent learner``: train LOGO from a config, in-process or over ROS topics.

Parameters (config/learner.yaml; see :mod:`logo_agent.nodes.learner_setup`): ``config``,
``overrides``, ``backend`` ('' / inprocess / ros), ``namespaces``, ``ros_mode``,
``ros_timeout``, ``ros_connect_timeout``, ``ros_cmd_vel_stamped``, ``run_dir``,
``iterations``. With none it trains LOGO on the waypoint task in the in-process PyBullet
sim, guided by the shipped behavior policy.

Publishes ``~/progress`` (diagnostic_msgs/DiagnosticArray, one status per iteration whose
values are the metrics.csv row) and ``~/checkpoint`` (std_msgs/String, transient-local: the
path of the newest checkpoint, checkpoints/latest.pt; a torch-free checkpoints/latest.npz is
exported next to it). Training runs in a worker thread; Ctrl-C (or SIGTERM) lets the running
iteration finish, writes a final checkpoint and exits 0; a second Ctrl-C aborts at once.
Starting again with the same ``run_dir`` resumes.
"""
import argparse
import dataclasses
import logging
import math
import os
import signal
import sys
import threading
import time
import traceback
from typing import Any, Dict, List, Optional

from demo_recorder.node_skeleton import (
    dataclass_parameters, declare_parameters, node_args, node_parser, run_node,
)
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from logo_agent.core.config import ConfigError
from logo_agent.core.inference import export_npz
from logo_agent.core.policies import limit_torch_threads
from logo_agent.envs.robot import register
from logo_agent.envs.ros import RosTimeoutError
from logo_agent.nodes.learner_setup import (
    ensure_guidance, iteration_line, LearnerSettings, progress_values, resolve_experiment,
)
from logo_agent.training.rundir import TrainError
from logo_agent.training.trainer import Trainer
import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String


def build_parser() -> argparse.ArgumentParser:
    return node_parser('ros2 run logo_agent learner', 'Train a LOGO policy from a config, '
                       'in-process or over ROS topics.', 'config/learner.yaml', 'learner')


LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: The node's parameters and their defaults (LearnerSettings says what each means).
PARAMETERS = dataclass_parameters(LearnerSettings)


class TrainingFailed(RuntimeError):
    """Training stopped on an error (the one-line message says which)."""


class LearnerNode(Node):
    """Publishes progress and checkpoints of a Trainer running in a worker thread."""

    def __init__(self) -> None:
        super().__init__('learner')
        params = declare_parameters(self, PARAMETERS)
        params['overrides'] = tuple(params['overrides'])
        params['namespaces'] = tuple(params['namespaces']) or ('',)
        self.settings = LearnerSettings(**params)
        self.progress_pub = self.create_publisher(DiagnosticArray, '~/progress', 10)
        self.checkpoint_pub = self.create_publisher(String, '~/checkpoint', LATCHED)
        self.stop_requested = threading.Event()
        self.done = threading.Event()
        self.error: Optional[str] = None
        self.trainer = None
        self._published: Optional[int] = None  # iteration of the last announced checkpoint
        self.worker = threading.Thread(target=self._train, name='learner-train',
                                       daemon=True)

    # -- run_node's hooks ---------------------------------------------------------
    def spin_until_done(self) -> int:
        """Train in the worker thread while serving ROS; TrainingFailed if training failed."""
        self.worker.start()
        while not self.done.is_set():
            rclpy.spin_once(self, timeout_sec=0.1)
        return self._outcome()

    def wind_down(self) -> int:
        """Ctrl-C: let the running iteration finish and write a final checkpoint.

        A second Ctrl-C aborts at once (exit status 130).
        """
        self.get_logger().info('stopping: finishing the iteration, then a final checkpoint '
                               '(Ctrl-C again to abort)')
        self.stop_requested.set()
        try:
            self.done.wait()
        except KeyboardInterrupt:
            return 130
        return self._outcome()

    def _outcome(self) -> int:
        if self.error:
            raise TrainingFailed(self.error)
        return 0

    def deliver_checkpoint(self, linger: float = 3.0) -> None:
        """Give the last checkpoint announcement up to ``linger`` s to reach its subscribers.

        ``~/checkpoint`` is transient-local, which only helps while this process lives: a
        policy node whose discovery of the learner is not complete when training ends would
        otherwise never hear of the final checkpoint. Wait until some subscriber has matched,
        then until every matched one has acknowledged; never longer than ``linger`` in all.
        """
        if self._published in (None, 0):
            return
        deadline = time.monotonic() + linger
        pub = self.checkpoint_pub
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        left = deadline - time.monotonic()
        if left > 0 and pub.get_subscription_count() > 0:
            try:
                pub.wait_for_all_acked(Duration(seconds=left))
            except Exception:  # noqa: BLE001 - an rmw without acknowledgements: best effort
                time.sleep(min(left, 0.2))

    # -- worker thread ------------------------------------------------------------
    def _train(self) -> None:
        try:
            register()  # the robot envs (idempotent; register_all() may add them too)
            cfg, run_dir, resume = resolve_experiment(self.settings)
            if not resume:
                missing = cfg.guidance.checkpoint
                cfg = ensure_guidance(cfg, run_dir)
                if cfg.guidance.checkpoint != missing:
                    self.get_logger().info(f'no behavior policy at {missing}: trained one '
                                           f'into {cfg.guidance.checkpoint}')
            self.get_logger().info(
                f"{'resuming' if resume else 'starting'} {cfg.name} ({cfg.algorithm.name} "
                f'on {cfg.env.id} x{cfg.env.num_envs}) in {run_dir}')
            self.trainer = trainer = Trainer(
                dataclasses_replace_progress(cfg), run_dir, resume=resume)
            try:
                self._loop(trainer, cfg.train.iterations)
            finally:
                trainer.close()
        except (ConfigError, TrainError) as err:
            self.error = str(err).splitlines()[0]
        except Exception as err:  # noqa: BLE001 - report one line, keep the trace at debug
            text = str(err).strip()
            self.error = f'{type(err).__name__}: {text.splitlines()[0] if text else ""}'
            logging.getLogger(__name__).debug(traceback.format_exc())
        finally:
            self.done.set()

    def _loop(self, trainer: Any, iterations: int) -> None:
        """Trainer.run() with the stop flag and a publishing hook; recovers lost robots."""
        trainer.start()
        if trainer.iteration:  # resumed: the robot side can load it right away
            self._publish_checkpoint(trainer)
        elif trainer.cfg.env.id.startswith('logo_agent/Ros'):
            # A checkpoint of the untrained state, so that a robot lost during the first
            # iteration can be recovered from (see _recover).
            trainer.save_checkpoint('latest', eval_return=math.nan)
            self._published = 0  # not announced: nothing for a robot to load
        while True:
            try:
                trainer.run(should_stop=self.stop_requested.is_set,
                            on_iteration=lambda row: self._on_iteration(trainer, row,
                                                                        iterations))
                break
            except RosTimeoutError as err:
                k = trainer.interrupted_iteration
                k = trainer.iteration if k is None else k
                self.get_logger().warning(
                    f'iteration {k + 1}: robot lost ({err}); waiting for it to return, '
                    'the partial rollout is discarded')
                if not self._recover(trainer):
                    # Stopped while waiting: latest.pt stays the last complete state,
                    # unless complete iterations ran since (checkpoint_every > 1).
                    trainer.save_if_unsaved(stopped=True)
                    if trainer.cfg.train.plot:
                        trainer.plot()
                    break
                self.get_logger().info(f'robot back: continuing from the last complete '
                                       f'checkpoint (iteration {trainer.iteration})')
        if trainer.checkpoint_iteration is not None \
                and trainer.checkpoint_iteration != self._published:
            self._publish_checkpoint(trainer)  # the final one of a stop
        self.get_logger().info(f'stopped after iteration {trainer.iteration} in '
                               f'{trainer.run_dir}')

    def _on_iteration(self, trainer: Any, row: Dict[str, Any], iterations: int) -> None:
        self.get_logger().info(iteration_line(row, iterations))
        self._publish_progress(row, iterations)
        if trainer.checkpoint_iteration == trainer.iteration:  # latest.pt just written
            self._publish_checkpoint(trainer)

    def _recover(self, trainer: Any) -> bool:
        """Restore the last complete checkpoint once every robot answers a reset again.

        ``Trainer.restore`` reloads policy, normaliser, learner and RNG state from
        checkpoints/latest.pt (nothing written since is kept) and resets every env, which
        starts fresh episodes: the partial episodes die with the discarded rollout. Each
        attempt waits up to ros_timeout for the robots; returns False when stopped.
        """
        attempt = 0
        while not self.stop_requested.is_set():
            try:
                trainer.restore()
                return True
            except RosTimeoutError as err:
                attempt += 1
                if attempt == 1 or attempt % 10 == 0:
                    self.get_logger().warning(f'still waiting for the robot: {err}')
        return False

    # -- publishing ---------------------------------------------------------------
    def _publish_progress(self, row: Dict[str, Any], iterations: int) -> None:
        status = DiagnosticStatus()
        status.level = DiagnosticStatus.OK
        status.name = 'logo_agent/learner'
        status.hardware_id = self.trainer.cfg.env.id
        status.message = (f"iteration {row['iteration'] + 1}/{iterations}: eval_return "
                          f"{row.get('eval_return', math.nan):.3g}")
        status.values = [KeyValue(key=k, value=v) for k, v in progress_values(row)]
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [status]
        self.progress_pub.publish(msg)

    def _publish_checkpoint(self, trainer: Any) -> None:
        path = os.path.join(trainer.ckpt_dir, 'latest.pt')
        self._published = trainer.checkpoint_iteration
        try:
            export_npz(path, os.path.join(trainer.ckpt_dir, 'latest.npz'))
        except Exception as err:  # noqa: BLE001 - the .pt is the checkpoint; npz extra
            self.get_logger().warning(f'could not export latest.npz: {err}')
        self.checkpoint_pub.publish(String(data=path))


def dataclasses_replace_progress(cfg: Any) -> Any:
    """Turn off the tqdm bar inside the node (its log is the ROS log and ~/progress)."""
    return dataclasses.replace(cfg, train=dataclasses.replace(cfg.train, progress=False))


def main(args: Optional[List[str]] = None) -> int:
    argv = sys.argv if args is None else args
    build_parser().parse_args(node_args('learner', argv))
    limit_torch_threads()
    # SIGTERM stops as Ctrl-C does (finish the iteration, a final checkpoint), with the ROS
    # context still up to announce that checkpoint.
    return run_node('learner', LearnerNode, argv, spin=LearnerNode.spin_until_done,
                    on_interrupt=LearnerNode.wind_down, on_exit=LearnerNode.deliver_checkpoint,
                    stop_signals=(signal.SIGTERM,), errors=(ValueError, TrainingFailed))


if __name__ == '__main__':
    sys.exit(main())
