"""The run directory: what a training run leaves on disk, written and read back.

Layout::

    <run_dir>/config.yaml            resolved configuration
    <run_dir>/metrics.csv            one row per iteration (METRIC_COLUMNS)
    <run_dir>/checkpoints/latest.pt  every checkpoint_every iterations, with trainer state
    <run_dir>/checkpoints/best.pt    best evaluation return so far
    <run_dir>/tensorboard/           TensorBoard events
    <run_dir>/learning_curve.png     evaluation and training return vs environment steps

Every file is written atomically, except metrics.csv rows, which are appended and fsynced one
at a time (a row cut short by a kill is dropped when the file is read back on resume).
"""
import csv
import io
import math
import os
from typing import Any, Dict, List, Optional

from logo_agent.core.config import apply_overrides, ConfigError, ExperimentConfig, from_dict, \
    to_dict
from logo_agent.core.fileio import write_text
from logo_agent.core.plots import pyplot, save_figure
import numpy as np
import yaml


#: The columns of metrics.csv, in order. The first six and the eval rates are the contract;
#: new columns go at the end. ``train_success_rate`` / ``train_collision_rate``: over the
#: episodes that ended in the iteration's batch (sampled actions; NaN when none ended or the
#: env reports no success / collision).
METRIC_COLUMNS = [
    'iteration', 'env_steps', 'train_return', 'eval_return', 'delta_k', 'wall_time',
    'eval_return_std', 'eval_success_rate', 'eval_collision_rate', 'train_episodes',
    'improve_accepted', 'improve_kl', 'guide_accepted', 'guide_kl', 'cost_mean',
    'discriminator_accuracy', 'value_loss', 'rollout_time', 'update_time', 'eval_time',
    'train_success_rate', 'train_collision_rate', 'policy_entropy', 'finish_steps',
]


class TrainError(RuntimeError):
    """A run cannot start or resume (one-line message)."""


class RunDir:
    """The files of one run under ``path`` (config.yaml, metrics.csv, the learning curve).

    It stands for its path wherever one is taken (``os.fspath``, ``str``).
    """

    def __init__(self, path: str) -> None:
        self.path = os.path.abspath(path)
        self.metrics_path = os.path.join(self.path, 'metrics.csv')

    def __fspath__(self) -> str:
        return self.path

    def __str__(self) -> str:
        return self.path

    def write_config(self, cfg: ExperimentConfig) -> None:
        """Write the resolved ``cfg`` to config.yaml."""
        write_text(os.path.join(self.path, 'config.yaml'),
                   yaml.safe_dump(to_dict(cfg), sort_keys=False))

    def write_header(self) -> None:
        """Start metrics.csv afresh: the header row only."""
        write_text(self.metrics_path, ','.join(METRIC_COLUMNS) + '\n')

    def append_metrics(self, row: Dict[str, Any]) -> None:
        """Append one iteration's row (missing columns NaN, extra keys ignored), fsynced."""
        buf = io.StringIO()
        csv.DictWriter(buf, METRIC_COLUMNS, extrasaction='ignore').writerow(
            {k: row.get(k, math.nan) for k in METRIC_COLUMNS})
        with open(self.metrics_path, 'a', encoding='utf-8') as f:
            f.write(buf.getvalue())
            f.flush()
            os.fsync(f.fileno())

    def truncate_metrics(self, iterations: int) -> None:
        """Keep the rows of iterations ``0 .. iterations - 1`` only (one atomic rewrite).

        A last row cut short by a kill, rows that do not parse and duplicate iterations (the
        first one wins) are dropped.
        """
        rows: Dict[int, Dict[str, str]] = {}
        if os.path.isfile(self.metrics_path):
            with open(self.metrics_path, encoding='utf-8') as f:
                lines = f.read().splitlines(keepends=True)
            if lines and not lines[-1].endswith('\n'):
                lines.pop()  # a row cut short by a kill
            for r in csv.DictReader(lines):
                try:
                    it = int(r['iteration'])
                except (TypeError, ValueError):
                    continue
                if it < iterations:
                    rows.setdefault(it, r)
        # One atomic rewrite: a kill while resuming cannot lose the rows kept so far.
        buf = io.StringIO()
        out = csv.DictWriter(buf, METRIC_COLUMNS, extrasaction='ignore')
        out.writeheader()
        for it in sorted(rows):
            out.writerow({k: rows[it].get(k, math.nan) for k in METRIC_COLUMNS})
        write_text(self.metrics_path, buf.getvalue())

    def plot(self, title: str) -> None:
        """Write learning_curve.png (eval and train return vs env steps) atomically."""
        plt = pyplot()

        rows = read_metrics(self.path)
        if not rows:
            return
        steps = np.array([r['env_steps'] for r in rows])
        fig, ax = plt.subplots(figsize=(6, 4))
        for key, style in (('eval_return', 'o-'), ('train_return', '.-')):
            y = np.array([r[key] for r in rows])
            ok = np.isfinite(y)
            if ok.any():
                ax.plot(steps[ok], y[ok], style, label=key, markersize=3)
        ax.set_xlabel('environment steps')
        ax.set_ylabel('return')
        ax.set_title(title)
        ax.grid(alpha=0.3)
        ax.legend()
        fig.tight_layout()
        save_figure(fig, os.path.join(self.path, 'learning_curve.png'), dpi=100)

    def tensorboard_writer(self, enabled: bool) -> Optional[Any]:
        """Return a SummaryWriter on tensorboard/ when ``enabled``, else None."""
        if not enabled:
            return None
        # optional: tensorboard's import costs about a second; only runs that log pay it
        from torch.utils.tensorboard import SummaryWriter
        return SummaryWriter(os.path.join(self.path, 'tensorboard'))


def read_metrics(run_dir: str) -> List[Dict[str, float]]:
    """Return the rows of ``run_dir``/metrics.csv as floats (empty cells NaN), [] if absent."""
    path = os.path.join(run_dir, 'metrics.csv')
    if not os.path.isfile(path):
        return []
    with open(path, encoding='utf-8') as f:
        return [{k: float(v) if v not in ('', None) else math.nan for k, v in r.items()}
                for r in csv.DictReader(f)]


def load_run_config(run_dir: str, overrides=()) -> ExperimentConfig:
    """Read a run directory's resolved config.yaml, with ``key=value`` overrides applied."""
    path = os.path.join(run_dir, 'config.yaml')
    if not os.path.isfile(path):
        raise TrainError(f'{run_dir}: no config.yaml (not a run directory)')
    with open(path, encoding='utf-8') as f:
        data = yaml.safe_load(f)
    try:
        return from_dict(ExperimentConfig, apply_overrides(data, overrides))
    except ConfigError as exc:
        raise ConfigError(f'{exc} (in {path})') from None
