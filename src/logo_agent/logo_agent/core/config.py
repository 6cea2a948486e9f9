"""Frozen configuration dataclasses, filled from YAML (``config/experiments/*.yaml``).

``load_config(path, overrides)`` reads a YAML file, merges in the file it names as ``base:``
(and that file's base, ...), applies ``key.sub=value`` overrides (values parsed as YAML), and
builds ``ExperimentConfig``. An unknown key, a wrong type or an invalid value raises
``ConfigError`` whose one-line message names the key and the file that gave it.
"""
import dataclasses
import os
import typing
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import yaml

ALGORITHMS = ('logo', 'trpo', 'gail', 'pofd', 'bc', 'bc_trpo', 'dapg')
#: How behavior cloning sets a Gaussian policy's std (``AlgoConfig.bc_std``).
BC_STD = ('keep', 'demonstrations', 'fit')
#: Each line search's own backtrack coefficient (official: the authors' code's 0.5).
BACKTRACK_COEFF = {'ours': 0.8, 'official': 0.5}


class ConfigError(ValueError):
    """A configuration problem; the message names the key (and the file when known)."""


def _require(cond: bool, key: str, msg: str) -> None:
    if not cond:
        raise ConfigError(f'{key}: {msg}')


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    """Training and evaluation environments (Gymnasium ids, after ``register_all()``)."""

    #: Training env id (sparse or delayed reward).
    id: str = 'DelayedInvertedDoublePendulum-v5'  # noqa: A003
    #: Keyword arguments for ``gymnasium.make(id, **kwargs)``.
    kwargs: Dict[str, Any] = dataclasses.field(default_factory=dict)
    #: Evaluation env id (the dense env); None = the training env.
    eval_id: Optional[str] = None
    eval_kwargs: Dict[str, Any] = dataclasses.field(default_factory=dict)
    #: Parallel copies stepped in lock-step (batched policy forward).
    num_envs: int = 8
    #: Worker processes the num_envs envs are spread over: 0 = all in the trainer's process;
    #: N (1..num_envs) = N processes, each stepping its share while the others step theirs
    #: (same batches bit for bit). Pays off when an env step costs more than a pipe round trip
    #: (benchmarks/results/rollout_workers.md); ROS envs always step in the trainer's process.
    workers: int = 0
    #: With workers >= 1: each worker collects its whole share of the batch with its own copy
    #: of the policy (one message per batch instead of one per step), and every env draws
    #: its actions from a stream of its own, seeded from the run's. Other batches than with
    #: false (one stream for all envs), the same statistics; the policy's forward pass on a
    #: share of the envs rounds differently from one on all, so the batch depends on the
    #: share sizes. Pays off where one env step is cheap next to a pipe round trip (MuJoCo).
    collect_in_workers: bool = False
    #: Task name written into checkpoints (robot tasks); None for MuJoCo.
    task: Optional[str] = None

    def __post_init__(self) -> None:
        _require(bool(self.id), 'env.id', 'must be a Gymnasium env id')
        _require(self.num_envs >= 1, 'env.num_envs', f'must be >= 1, got {self.num_envs}')
        _require(0 <= self.workers <= self.num_envs, 'env.workers',
                 'must be 0 (envs in the trainer process) or 1..env.num_envs '
                 f'({self.num_envs}) worker processes, got {self.workers}')
        _require(isinstance(self.collect_in_workers, bool), 'env.collect_in_workers',
                 f'must be true or false, got {self.collect_in_workers!r}')
        _require(not self.collect_in_workers or self.workers >= 1, 'env.collect_in_workers',
                 'needs env.workers >= 1 (the processes that collect the shares)')


@dataclasses.dataclass(frozen=True)
class AlgoConfig:
    """TRPO machinery and the choice of algorithm (paper, appendix "Implementation Details")."""

    #: One of logo, trpo (also expert TRPO on a dense env), gail, pofd, bc, bc_trpo, dapg.
    name: str = 'logo'
    #: false (default): raw observations reach every network unchanged, as in the authors'
    #: code (delayed IDP, 3 seeds: LOGO best 100% of the dense expert in all raw, 2 of 3 seeds
    #: stalled at 3-4% normalised; benchmarks/results/idp_ablations.md; sparse Hopper, 1M
    #: steps, 3 seeds: 1131 +- 885 raw vs 1629 +- 800 normalised, within the spread;
    #: hopper_normalizer.md; both measured with the inputs clipped to +-10).
    #: true: running statistics warmed up on one batch of pi_0 (not counted in env_steps),
    #: then updated once per iteration before the trust-region steps with every net
    #: re-expressed (no policy changes but the steps'); BC-initialised policies keep the
    #: demonstrations' statistics.
    normalize_obs: bool = False
    #: Clip every (normalised) network input to [-obs_clip, obs_clip]; null: no clip (the
    #: authors' code). It reaches the policy, V_R, V_C and the discriminator's inputs (the
    #: demonstrations' too), and travels in checkpoints to the policy node.
    obs_clip: Optional[float] = None
    gamma: float = 0.99
    gae_lambda: float = 0.95
    #: delta: trust region of the policy-improvement step.
    max_kl: float = 0.01
    #: Added to the Fisher matrix in conjugate gradient (F + damping I).
    damping: float = 0.01
    cg_iters: int = 10
    backtrack_iters: int = 10
    #: Step fraction per backtrack; null: the line search's own (ours 0.8, official 0.5 as in
    #: the authors' code). A value given is used with either rule.
    backtrack_coeff: Optional[float] = None
    #: Line-search acceptance: ours (mean KL <= bound and the surrogate improves) or official
    #: (the authors' code: surrogate improvement > 0.1 of the linear prediction, no KL check).
    line_search: str = 'ours'
    #: Fisher-vector product: analytic (J^T M J by hand on one kept forward pass; about half
    #: the time of hessian) or hessian (double back-prop of the mean KL). Both equal the KL
    #: Hessian (tests).
    fvp: str = 'analytic'
    #: Estimate the Fisher matrix on every k-th time step of the batch (all envs at each):
    #: conjugate gradient then costs about 1/k. 1: the whole batch (the authors' code); OpenAI
    #: Baselines' TRPO uses every 5th sample. The line search checks the KL bound on the
    #: whole batch either way. Keep 2500 samples or more in F: measured, the step is then
    #: within cosine 0.985 of the whole batch's (1000 samples: 0.89, and a full step past
    #: the bound; benchmarks/results/update_value_iters.md).
    fisher_stride: int = 1
    #: L-BFGS iterations per value fit.
    value_iters: int = 25
    value_l2: float = 1e-3
    #: Fit V_R and V_C on their own threads as soon as their returns are known, beside the
    #: trust-region steps, which read neither (a second core does the fits; the numbers are
    #: bit-identical to fitting them one after the other).
    overlap_value_fits: bool = True
    normalize_advantages: bool = True
    hidden: Tuple[int, ...] = (128, 128)
    activation: str = 'tanh'
    log_std_init: float = 0.0
    #: float32 (default: ~2x faster updates) or float64 (the authors' code, and the MuJoCo
    #: configs'). On delayed IDP every method learns slower in plain float32: conjugate
    #: gradient on its ill-conditioned Fisher matrices loses precision (see direction_dtype).
    dtype: str = 'float32'
    #: Precision of the trust-region step direction F^-1 g (the Fisher products on a copy of
    #: the policy, and conjugate gradient); null: the same as dtype. float64 with dtype
    #: float32: on delayed IDP batches the step is then 1.8% from float64's (median; 32% in
    #: plain float32), and float32 runs learn as float64 ones do
    #: (benchmarks/results/update_value_iters.md).
    direction_dtype: Optional[str] = None
    #: POfD: weight of the discriminator reward added to the environment reward (0.1: the
    #: default reward_coeff of the public POfD reimplementation on OpenAI baselines' GAIL).
    pofd_lambda: float = 0.1
    #: DAPG: the demonstrations enter the augmented gradient with advantage
    #: lambda_0 * lambda_1 ** k against the policy's advantages normalised to unit spread, as
    #: mjrl's DAPG applies them (hand_dapg's dapg.txt: lam_0 0.01, lam_1 0.95; the DAPG
    #: paper's text scales lambda_0 by the batch's max advantage, which its code does not).
    dapg_lambda_0: float = 0.01
    dapg_lambda_1: float = 0.95
    bc_epochs: int = 50
    bc_lr: float = 1e-3
    bc_batch_size: int = 64
    #: The Gaussian policy's std under behavior cloning: keep (the std stays exp(log_std_init),
    #: 1.0: the LOGO authors' saved BC models), demonstrations (set to the demonstrations'
    #: per-dimension action spread, as DAPG's code does), fit (learned with the mean by
    #: maximum likelihood; it shrinks to the demonstrations' residual, 0.11-0.13 on the
    #: authors' Hopper data). With keep and demonstrations the mean is fitted by squared error
    #: (mjrl's BC loss). null: the method's reference (dapg: demonstrations; bc, bc_trpo: keep).
    bc_std: Optional[str] = None

    def __post_init__(self) -> None:
        _require(self.name in ALGORITHMS, 'algorithm.name',
                 f'must be one of {", ".join(ALGORITHMS)}, got {self.name!r}')
        _require(0.0 < self.gamma <= 1.0, 'algorithm.gamma', 'must be in (0, 1]')
        _require(0.0 <= self.gae_lambda <= 1.0, 'algorithm.gae_lambda', 'must be in [0, 1]')
        _require(self.max_kl > 0.0, 'algorithm.max_kl', 'must be > 0')
        _require(self.damping >= 0.0, 'algorithm.damping', 'must be >= 0')
        _require(self.cg_iters >= 1, 'algorithm.cg_iters', 'must be >= 1')
        _require(self.fisher_stride >= 1, 'algorithm.fisher_stride', 'must be >= 1')
        _require(self.backtrack_coeff is None or 0.0 < self.backtrack_coeff < 1.0,
                 'algorithm.backtrack_coeff', "must be in (0, 1), or null (the rule's own)")
        _require(self.obs_clip is None or self.obs_clip > 0.0, 'algorithm.obs_clip',
                 f'must be > 0, or null (no clip), got {self.obs_clip!r}')
        _require(self.bc_std in (None,) + BC_STD, 'algorithm.bc_std',
                 f'must be one of {", ".join(BC_STD)}, or null (the reference of the method), '
                 f'got {self.bc_std!r}')
        _require(self.dapg_lambda_0 >= 0.0, 'algorithm.dapg_lambda_0', 'must be >= 0')
        _require(0.0 < self.dapg_lambda_1 <= 1.0, 'algorithm.dapg_lambda_1', 'must be in (0, 1]')
        _require(self.line_search in ('ours', 'official'), 'algorithm.line_search',
                 f"must be 'ours' or 'official', got {self.line_search!r}")
        _require(self.fvp in ('analytic', 'hessian'), 'algorithm.fvp',
                 "must be 'analytic' or 'hessian'")
        _require(self.dtype in ('float32', 'float64'), 'algorithm.dtype',
                 "must be 'float32' or 'float64'")
        _require(self.direction_dtype in (None, 'float32', 'float64'),
                 'algorithm.direction_dtype', "must be null, 'float32' or 'float64'")
        _require(self.activation in ('tanh', 'relu'), 'algorithm.activation',
                 "must be 'tanh' or 'relu'")
        _require(len(self.hidden) >= 1 and all(h > 0 for h in self.hidden),
                 'algorithm.hidden', 'must be a non-empty list of positive widths')

    @property
    def bc_std_mode(self) -> str:
        """``bc_std``, else the reference's: demonstrations for dapg, keep otherwise."""
        if self.bc_std is not None:
            return self.bc_std
        return 'demonstrations' if self.name == 'dapg' else 'keep'

    @property
    def line_search_backtrack(self) -> float:
        """The backtrack coefficient in use: ``backtrack_coeff``, else the rule's own."""
        if self.backtrack_coeff is not None:
            return self.backtrack_coeff
        return BACKTRACK_COEFF[self.line_search]

    @property
    def torch_dtype(self):
        import torch  # lazy: the policy node reads configs without torch
        return getattr(torch, self.dtype)  # validated: 'float32' or 'float64'

    @property
    def torch_direction_dtype(self):
        """The torch dtype of the step direction (``direction_dtype``, else ``dtype``)."""
        import torch  # lazy: the policy node reads configs without torch
        return getattr(torch, self.direction_dtype or self.dtype)


#: ``guidance.path`` values that name a dataset, not a file (``minari:DATASET_ID``).
DATASET_PREFIXES = ('minari:',)


@dataclasses.dataclass(frozen=True)
class GuidanceConfig:
    """Where pi_b or its demonstrations come from, and the delta_k schedule."""

    #: none, policy (known pi_b from a checkpoint) or demonstrations (discriminator).
    type: str = 'none'  # noqa: A003
    #: type policy: checkpoint of pi_b (its observation is o(s)), or an SB3 model.zip.
    checkpoint: Optional[str] = None
    #: type demonstrations: .npz (observations, actions), a bag (demo_recorder) or
    #: minari:DATASET_ID (a local Minari dataset).
    path: Optional[str] = None
    #: o(s): observation indices pi_b / the demonstrations see; None = all (full observation).
    projection: Optional[List[int]] = None
    delta_0: float = 0.2
    alpha: float = 0.9
    #: No decay for k <= k_delta; -1: delta_k stays delta_0 (the authors' code).
    k_delta: int = 5
    #: Guidance stops once a decay takes delta_k to this or below (the authors' code guides
    #: while delta_k > 6e-7).
    floor: float = 6e-7
    window: int = 10
    #: Guidance step samples: reuse pi_k's batch (authors' code) or fresh from pi_{k+1/2}.
    batch: str = 'reuse'
    discriminator_lr: float = 3e-4
    #: Full-batch Adam steps per iteration (the authors' code: 1).
    discriminator_updates: int = 1
    discriminator_hidden: Tuple[int, ...] = (128, 128)
    #: C from the discriminator: log_one_minus_b (log(1 - B) <= 0, the authors' code),
    #: neg_log_b (-log B >= 0, the paper's text) or logit (log((1 - B) / B)); GAIL and POfD
    #: use the reward -C. A negative C is a survival bonus: right where episodes end in
    #: failure (MuJoCo), wrong where they end in success (robot tasks: neg_log_b). See README.
    discriminator_cost: str = 'log_one_minus_b'
    #: Terminated episodes move to an absorbing state whose cost B learns and the returns
    #: carry (Discriminator-Actor-Critic): ending an episode is then not free of C, so a
    #: positive C does not pay for ending early, nor a negative one for lasting. Needs the
    #: demonstrations' episode ends (bags: every episode; .npz: a `terminals` array).
    absorbing: bool = True
    #: Demonstration episodes to learn from: all, or only those that reached their goal
    #: (reached: a behavior that times out demonstrates what it did instead of the task, e.g.
    #: waiting in front of an obstacle). Bags with goals: the goal episodes at their goal;
    #: hindsight segments all reach theirs; .npz: episodes ending in terminals code 1.
    demo_episodes: str = 'all'
    #: Keep only the first max_demos demonstration samples.
    max_demos: Optional[int] = None
    #: Keep the first N observation columns of the file (official -v2 IDP arrays: 11 -> 9).
    demo_obs_columns: Optional[int] = None

    def __post_init__(self) -> None:
        _require(self.type in ('none', 'policy', 'demonstrations'), 'guidance.type',
                 f'must be none, policy or demonstrations, got {self.type!r}')
        if self.type == 'policy':
            _require(bool(self.checkpoint), 'guidance.checkpoint',
                     'is required when guidance.type is policy')
        if self.type == 'demonstrations':
            _require(bool(self.path), 'guidance.path',
                     'is required when guidance.type is demonstrations: a bag, an .npz or '
                     'minari:DATASET_ID, e.g. --set guidance.path=demos/my_bag')
        _require(self.delta_0 >= 0.0, 'guidance.delta_0', 'must be >= 0')
        _require(0.0 < self.alpha <= 1.0, 'guidance.alpha', 'must be in (0, 1]')
        _require(self.k_delta >= -1, 'guidance.k_delta', 'must be >= -1')
        _require(self.window >= 1, 'guidance.window', 'must be >= 1')
        _require(self.discriminator_cost in ('log_one_minus_b', 'neg_log_b', 'logit'),
                 'guidance.discriminator_cost',
                 f'must be log_one_minus_b, neg_log_b or logit, got {self.discriminator_cost!r}')
        _require(self.batch in ('reuse', 'fresh'), 'guidance.batch',
                 "must be 'reuse' or 'fresh'")
        _require(self.demo_episodes in ('all', 'reached'), 'guidance.demo_episodes',
                 f"must be 'all' or 'reached', got {self.demo_episodes!r}")
        if self.projection is not None:
            _require(len(self.projection) > 0, 'guidance.projection',
                     'must list at least one observation index (or be null)')


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Budget, seeding, evaluation and checkpointing."""

    iterations: int = 40
    #: Environment steps per iteration (across all envs).
    batch_size: int = 5000
    seed: int = 0
    #: Deterministic evaluation every N iterations (and after the last).
    eval_every: int = 1
    eval_episodes: int = 5
    #: true: evaluate in a worker process while the next iteration collects and updates (the
    #: same numbers and metrics rows as evaluating in between; ROS envs always evaluate in
    #: between). Off by default: on the shared 2-core machine a 40-iteration delayed-IDP run
    #: took 8% longer with it (no idle core: the worker slowed the next rollout by more
    #: than the evaluation time it hid; benchmarks/results/rollout_workers.md). The robot
    #: configs turn it on: there it saves 16-28% of an iteration on an idle 2-core machine.
    eval_worker: bool = False
    #: The returns that decide delta_k and make train_return: true, every episode pi_k's
    #: batch started, those the batch cut each run on to its end with pi_k (the authors'
    #: sampler finishes every episode it starts); false, only those that ended inside the
    #: batch, which over-weights short episodes (sparse Hopper after one BC-TRPO iteration:
    #: 0.040 against 0.181; benchmarks/episode_bias.py). The extra steps train nothing and
    #: are not in env_steps; metrics.csv counts them in finish_steps.
    finish_episodes: bool = True
    checkpoint_every: int = 1
    #: Also keep checkpoints/iter_XXXX.pt every N iterations (0 = never); for behavior data.
    snapshot_every: int = 0
    progress: bool = True
    tensorboard: bool = True
    plot: bool = True
    #: Seconds between redraws of learning_curve.png while training (about 0.35 s a draw); it
    #: is always drawn after the last iteration and on a stop. null: only then.
    plot_interval: Optional[float] = 20.0

    def __post_init__(self) -> None:
        _require(self.iterations >= 1, 'train.iterations', 'must be >= 1')
        _require(self.plot_interval is None or self.plot_interval >= 0.0,
                 'train.plot_interval', 'must be >= 0 seconds, or null (only at the end)')
        _require(self.batch_size >= 1, 'train.batch_size', 'must be >= 1')
        _require(self.eval_every >= 1, 'train.eval_every', 'must be >= 1')
        _require(self.eval_episodes >= 1, 'train.eval_episodes', 'must be >= 1')
        _require(self.checkpoint_every >= 1, 'train.checkpoint_every', 'must be >= 1')


@dataclasses.dataclass(frozen=True)
class ExperimentConfig:
    name: str = 'experiment'
    env: EnvConfig = dataclasses.field(default_factory=EnvConfig)
    algorithm: AlgoConfig = dataclasses.field(default_factory=AlgoConfig)
    guidance: GuidanceConfig = dataclasses.field(default_factory=GuidanceConfig)
    train: TrainConfig = dataclasses.field(default_factory=TrainConfig)

    def __post_init__(self) -> None:
        if self.algorithm.name == 'logo':
            _require(self.guidance.type != 'none', 'guidance.type',
                     'algorithm logo needs guidance (policy or demonstrations)')
        if self.algorithm.name in ('gail', 'pofd', 'bc', 'bc_trpo', 'dapg'):
            _require(self.guidance.type == 'demonstrations', 'guidance.type',
                     f'algorithm {self.algorithm.name} needs demonstrations')
        if self.algorithm.name in ('bc', 'bc_trpo', 'dapg'):
            _require(self.guidance.projection is None, 'guidance.projection',
                     f'{self.algorithm.name} needs full-state demonstrations (the paper: '
                     'BC-TRPO and DAPG cannot use censored data)')
        _require(self.train.batch_size >= self.env.num_envs, 'train.batch_size',
                 'must be at least env.num_envs')


def _convert(value: Any, tp: Any, key: str) -> Any:
    """Check ``value`` against the annotation ``tp`` (and convert lists to tuples)."""
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is Any:
        return value
    if origin is typing.Union:
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        return _convert(value, inner[0], key)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, Mapping):
            raise ConfigError(f'{key}: must be a mapping, got {type(value).__name__}')
        return from_dict(tp, value, key)
    if origin in (list, tuple, List, Tuple, Sequence):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f'{key}: must be a list, got {type(value).__name__}')
        item_tp = args[0] if args else Any
        items = [_convert(v, item_tp, f'{key}[{i}]') for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if origin in (dict, Dict):
        if not isinstance(value, Mapping):
            raise ConfigError(f'{key}: must be a mapping, got {type(value).__name__}')
        return dict(value)
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f'{key}: must be true or false, got {value!r}')
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f'{key}: must be an integer, got {value!r}')
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f'{key}: must be a number, got {value!r}')
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f'{key}: must be a string, got {value!r}')
        return value
    return value


def from_dict(cls: Any, data: Mapping[str, Any], prefix: str = '') -> Any:
    fields = {f.name: f for f in dataclasses.fields(cls)}
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for key, value in data.items():
        full = f'{prefix}.{key}' if prefix else str(key)
        if key not in fields:
            raise ConfigError(f'{full}: unknown key (known: {", ".join(sorted(fields))})')
        kwargs[key] = _convert(value, hints[key], full)
    try:
        return cls(**kwargs)
    except ConfigError as exc:
        if prefix and not str(exc).startswith(prefix):
            raise ConfigError(f'{prefix}.{exc}') from None
        raise


def to_dict(cfg: Any) -> Dict[str, Any]:
    def plain(v: Any) -> Any:
        if dataclasses.is_dataclass(v):
            return {f.name: plain(getattr(v, f.name)) for f in dataclasses.fields(v)}
        if isinstance(v, (list, tuple)):
            return [plain(x) for x in v]
        if isinstance(v, dict):
            return {k: plain(x) for k, x in v.items()}
        return v
    return plain(cfg)


def apply_overrides(data: Dict[str, Any], overrides: Sequence[str]) -> Dict[str, Any]:
    """Apply ``a.b.c=value`` strings (value parsed as YAML) to a nested dict."""
    for item in overrides:
        if '=' not in item:
            raise ConfigError(f'--set {item!r}: expected key=value, e.g. train.seed=3')
        key, raw = item.split('=', 1)
        parts = key.strip().split('.')
        node = data
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(f'--set {key}: {part} is not a mapping')
        try:
            node[parts[-1]] = yaml.safe_load(raw)
        except yaml.YAMLError:
            raise ConfigError(f'--set {key}: value {raw!r} is not valid YAML') from None
    return data


#: The key naming the file an experiment file inherits from (relative to the file).
BASE_KEY = 'base'
#: A key path (``('guidance', 'path')``) -> the file that gave its value (mappings merged
#: from several files have no entry: their keys do).
Origins = Dict[Tuple[str, ...], str]


def _read_mapping(path: str) -> Dict[str, Any]:
    """Return one YAML file's top-level mapping; ConfigError naming the file otherwise."""
    try:
        with open(path, 'r', encoding='utf-8') as f:
            data = yaml.safe_load(f) or {}
    except yaml.YAMLError as exc:
        line = getattr(getattr(exc, 'problem_mark', None), 'line', None)
        where = f' (line {line + 1})' if line is not None else ''
        raise ConfigError(f'{path}: not valid YAML{where}') from None
    if not isinstance(data, dict):
        raise ConfigError(f'{path}: top level must be a mapping')
    return data


def _file_relative_paths(data: Dict[str, Any], path: str) -> None:
    """Make the file's own guidance paths absolute against the file's directory (in place).

    A file's own paths are relative to the file, found or not (so a missing one is reported
    where the file means it); ``--set`` paths are resolved later by ``resolve_paths``.
    """
    base = os.path.dirname(os.path.abspath(path))
    guidance = data.get('guidance')
    if isinstance(guidance, dict):
        for name in ('checkpoint', 'path'):
            value = guidance.get(name)
            if isinstance(value, str) and value and not os.path.isabs(value) and not \
                    value.startswith(DATASET_PREFIXES):
                guidance[name] = os.path.normpath(os.path.join(base, value))


def _merge(into: Dict[str, Any], data: Mapping[str, Any], path: str, origins: Origins,
           prefix: Tuple[str, ...] = ()) -> None:
    """Deep-merge ``data`` (from ``path``) into ``into``: mappings merge, other values replace."""
    for key, value in data.items():
        here = prefix + (str(key),)
        if isinstance(value, dict) and isinstance(into.setdefault(key, {}), dict):
            _merge(into[key], value, path, origins, here)
        else:
            into[key] = value
            _claim(origins, here, path)


def _claim(origins: Origins, key: Tuple[str, ...], path: str) -> None:
    """Record that ``path`` gave ``key`` its whole value (what was under it is gone)."""
    for known in [k for k in origins if k[:len(key)] == key]:
        del origins[known]
    origins[key] = path


def read_experiment(path: str, _chain: Tuple[str, ...] = ()) -> Tuple[Dict[str, Any], Origins]:
    """Return an experiment file's data with its ``base:`` chain merged in, and each key's file.

    ``base: other.yaml`` (relative to the file) names a file whose keys this one inherits:
    mappings merge key by key, every other value (a list included) replaces the base's.
    A missing base and a cycle of bases are one-line ConfigErrors naming the file.
    """
    real = os.path.realpath(path)
    if real in _chain:
        names = ' -> '.join(os.path.basename(p) for p in _chain + (real,))
        raise ConfigError(f'{path}: base: the files inherit from each other ({names}); '
                          'remove one of the base: keys')
    data = _read_mapping(path)
    _file_relative_paths(data, path)
    base = data.pop(BASE_KEY, None)
    merged: Dict[str, Any] = {}
    origins: Origins = {}
    if base is not None:
        if not isinstance(base, str) or not base:
            raise ConfigError(f'{BASE_KEY}: must be the path of another experiment file, got '
                              f'{base!r} (in {path})')
        base_path = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(path)), base))
        if not os.path.isfile(base_path):
            raise ConfigError(f'{BASE_KEY}: no such config file {base_path} (in {path}; '
                              'the base is relative to the file that names it)')
        merged, origins = read_experiment(base_path, _chain + (real,))
    _merge(merged, data, path, origins)
    return merged, origins


def _origin_of(message: str, origins: Origins, default: str) -> str:
    """Return the file that gave the key an error message starts with (``key: ...``).

    That is the file that set the key, or the value it lies in; ``default`` for a key that
    no file set (left at its default).
    """
    key = message.split(': ', 1)[0]
    parts = tuple(part.split('[', 1)[0] for part in key.split('.'))
    while parts:
        if parts in origins:
            return origins[parts]
        parts = parts[:-1]
    return default


def load_config(path: str, overrides: Sequence[str] = ()) -> ExperimentConfig:
    """Load an experiment YAML file (and its ``base:`` chain); errors name the key and the file.

    The file named is the one that gave the offending key its value: the experiment file, or
    the base it inherits the key from (a ``--set`` key, or one left at its default: the
    experiment file).
    """
    if not os.path.isfile(path):
        raise ConfigError(f'{path}: no such config file')
    data, origins = read_experiment(path)
    for item in overrides:  # a --set key is the experiment file's
        _claim(origins, tuple(item.split('=', 1)[0].strip().split('.')), path)
    try:
        data = apply_overrides(data, overrides)
        cfg = from_dict(ExperimentConfig, data)
    except ConfigError as exc:
        where = _origin_of(str(exc), origins, path)
        if os.path.abspath(where) != os.path.abspath(path):
            where = f'{where}, the base of {path}'
        raise ConfigError(f'{exc} (in {where})') from None
    return resolve_paths(cfg, os.path.dirname(os.path.abspath(path)))


def resolve_paths(cfg: ExperimentConfig, base: str) -> ExperimentConfig:
    """Resolve the relative guidance paths that ``--set`` gave.

    Such a path is made absolute against the config file's directory where only that directory
    has it; otherwise it stays relative to the working directory. (``load_config`` has already
    made the file's own paths absolute.)
    """
    g = cfg.guidance
    changes = {}
    for name in ('checkpoint', 'path'):
        value = getattr(g, name)
        if value and not os.path.isabs(value) and not value.startswith(DATASET_PREFIXES):
            cand = os.path.normpath(os.path.join(base, value))
            if os.path.exists(cand) or not os.path.exists(value):
                changes[name] = cand if os.path.exists(cand) else value
    if changes:
        cfg = dataclasses.replace(cfg, guidance=dataclasses.replace(g, **changes))
    return cfg
