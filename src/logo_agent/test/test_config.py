"""Experiment configs (logo_agent.core.config): shipped files, and mangled ones refused.

Every shipped config loads and carries the paper's hyperparameters; the robot configs name
registered envs and existing guidance; every mangled file (unknown key, wrong type,
out-of-range value, at any depth) raises a one-line ``ConfigError`` that names the offending
key and the file (property tests).
"""
import dataclasses
import glob
import os
import tempfile
import typing

import gymnasium
from hypothesis import given, HealthCheck, settings, strategies as st
from logo_agent.core import config as cfgmod
from logo_agent.core.checkpoint import load_checkpoint
from logo_agent.core.config import ConfigError, load_config
from logo_agent.core.demos import DemonstrationError, load_demonstration_set
from logo_agent.core.paths import config_dir
from logo_agent.envs.robot import ENV_IDS, register
from logo_agent.training.trainer import Trainer
import pytest
import yaml


BASE = {
    'name': 'harden',
    'env': {'id': 'logo_agent/KinematicWaypoint-v0', 'num_envs': 2, 'task': 'waypoint'},
    'algorithm': {'name': 'trpo', 'max_kl': 0.01},
    'guidance': {'type': 'none'},
    'train': {'iterations': 3, 'batch_size': 64},
}
SECTIONS = {'env': cfgmod.EnvConfig, 'algorithm': cfgmod.AlgoConfig,
            'guidance': cfgmod.GuidanceConfig, 'train': cfgmod.TrainConfig}
SETTINGS = settings(max_examples=120, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow])

NAN = st.just(float('nan'))
# (key, values that are out of range or not among the allowed names)
OUT_OF_RANGE = [
    ('env.num_envs', st.integers(max_value=0)),
    ('env.id', st.just('')),
    ('algorithm.name', st.text(min_size=1).filter(lambda s: s not in cfgmod.ALGORITHMS)),
    ('algorithm.gamma', st.one_of(NAN, st.floats(max_value=0.0), st.floats(min_value=1.0001))),
    ('algorithm.gae_lambda', st.one_of(st.floats(max_value=-1e-9),
                                       st.floats(min_value=1.0001))),
    ('algorithm.max_kl', st.one_of(NAN, st.floats(max_value=0.0))),
    ('algorithm.damping', st.one_of(NAN, st.floats(max_value=-1e-12))),
    ('algorithm.cg_iters', st.integers(max_value=0)),
    ('algorithm.fisher_stride', st.integers(max_value=0)),
    ('algorithm.backtrack_coeff', st.one_of(st.floats(max_value=0.0),
                                            st.floats(min_value=1.0))),
    ('algorithm.fvp', st.text().filter(lambda s: s not in ('analytic', 'hessian'))),
    ('algorithm.dtype', st.text().filter(lambda s: s not in ('float32', 'float64'))),
    ('algorithm.direction_dtype', st.text().filter(lambda s: s not in ('float32', 'float64'))),
    ('algorithm.activation', st.text().filter(lambda s: s not in ('tanh', 'relu'))),
    ('algorithm.hidden', st.one_of(st.just([]), st.lists(st.integers(max_value=0),
                                                         min_size=1, max_size=3))),
    ('guidance.type', st.text().filter(lambda s: s not in ('none', 'policy',
                                                           'demonstrations'))),
    ('guidance.delta_0', st.one_of(NAN, st.floats(max_value=-1e-12))),
    ('guidance.alpha', st.one_of(st.floats(max_value=0.0), st.floats(min_value=1.0001))),
    ('guidance.k_delta', st.integers(max_value=-2)),
    ('guidance.window', st.integers(max_value=0)),
    ('guidance.batch', st.text().filter(lambda s: s not in ('reuse', 'fresh'))),
    ('guidance.discriminator_cost', st.text().filter(
        lambda s: s not in ('log_one_minus_b', 'neg_log_b', 'logit'))),
    ('train.iterations', st.integers(max_value=0)),
    ('train.batch_size', st.integers(max_value=0)),
    ('train.eval_every', st.integers(max_value=0)),
    ('train.eval_episodes', st.integers(max_value=0)),
    ('train.checkpoint_every', st.integers(max_value=0)),
]

SCALARS = st.one_of(st.integers(), st.floats(allow_nan=False), st.text(max_size=8),
                    st.booleans(), st.lists(st.integers(), max_size=3),
                    st.dictionaries(st.text(min_size=1, max_size=4), st.integers(),
                                    max_size=2))


def _fields():
    out = []
    for section, cls in SECTIONS.items():
        hints = typing.get_type_hints(cls)
        out += [(f'{section}.{f.name}', hints[f.name]) for f in dataclasses.fields(cls)]
    return out


def _accepts(tp, value) -> bool:
    """Whether ``value`` has the YAML type the annotation asks for (None only if Optional)."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if tp is typing.Any:
        return True
    if origin is typing.Union:
        return any(_accepts(a, value) for a in args if a is not type(None)) or (
            value is None and type(None) in args)
    if origin in (list, tuple):
        return isinstance(value, list) and all(_accepts(args[0], v) for v in value)
    if origin is dict:
        return isinstance(value, dict)
    if tp is bool:
        return isinstance(value, bool)
    if tp is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if tp is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if tp is str:
        return isinstance(value, str)
    raise AssertionError(f'unhandled annotation {tp}')


TYPED_FIELDS = [(k, tp) for k, tp in _fields() if tp is not typing.Any]


def _write(data) -> str:
    fd, path = tempfile.mkstemp(prefix='harden-', suffix='.yaml')
    with os.fdopen(fd, 'w') as f:
        yaml.safe_dump(data, f)
    return path


def _set(data, key, value):
    section, name = key.split('.', 1)
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in data.items()}
    out.setdefault(section, {})[name] = value
    return out


def _assert_refused(data, key):
    path = _write(data)
    try:
        with pytest.raises(ConfigError) as err:
            load_config(path)
    finally:
        os.unlink(path)
    msg = str(err.value)
    assert '\n' not in msg, msg
    assert key in msg, f'{key!r} not named in {msg!r}'
    assert path in msg, f'file not named in {msg!r}'


def test_base_config_is_valid():
    path = _write(BASE)
    try:
        assert load_config(path).train.iterations == 3
    finally:
        os.unlink(path)


@SETTINGS
@given(section=st.sampled_from(['', *SECTIONS]),
       name=st.text(alphabet='abcdefghijklmnopqrstuvwxyz_0123456789', min_size=1,
                    max_size=12),
       value=SCALARS)
def test_unknown_key_is_named_with_the_file(section, name, value):
    known = ({f.name for f in dataclasses.fields(SECTIONS[section])} if section else
             {f.name for f in dataclasses.fields(cfgmod.ExperimentConfig)})
    if name in known:
        return
    key = f'{section}.{name}' if section else name
    data = dict(BASE, **{name: value}) if not section else _set(BASE, key, value)
    _assert_refused(data, key)


@SETTINGS
@given(field=st.sampled_from(TYPED_FIELDS), value=SCALARS, data=st.data())
def test_wrong_type_is_named_with_the_file(field, value, data):
    key, tp = field
    if _accepts(tp, value):
        return  # not a wrong type for this key
    _assert_refused(_set(BASE, key, value), key)


@SETTINGS
@given(case=st.sampled_from(range(len(OUT_OF_RANGE))), data=st.data())
def test_out_of_range_value_is_named_with_the_file(case, data):
    key, strategy = OUT_OF_RANGE[case]
    value = data.draw(strategy)
    _assert_refused(_set(BASE, key, value), key)


@SETTINGS
@given(section=st.sampled_from(list(SECTIONS)), value=st.one_of(
    st.integers(), st.text(max_size=5), st.lists(st.integers(), max_size=2)))
def test_section_that_is_not_a_mapping_is_named(section, value):
    _assert_refused(dict(BASE, **{section: value}), section)


@pytest.mark.parametrize('override,key', [
    ('algorithm.gamma=nan', 'algorithm.gamma'),
    ('train.batch_sise=3', 'train.batch_sise'),
    ('train.iterations=[1]', 'train.iterations'),
    ('guidance.projection=[]', 'guidance.projection'),
])
def test_bad_overrides_are_named_with_the_file(override, key):
    path = _write(BASE)
    try:
        with pytest.raises(ConfigError) as err:
            load_config(path, [override])
    finally:
        os.unlink(path)
    assert key in str(err.value) and path in str(err.value) and '\n' not in str(err.value)


@pytest.mark.parametrize('text', ['env: [unclosed', 'just a string', '- a\n- b\n', '\t:'])
def test_malformed_yaml_names_the_file(tmp_path, text):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(ConfigError) as err:
        load_config(str(path))
    assert str(path) in str(err.value) and '\n' not in str(err.value)


ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..', '..'))
CONFIGS = sorted(glob.glob(os.path.join(ROOT, 'config', 'experiments', 'mujoco_*.yaml')))


def test_configs_exist():
    assert len(CONFIGS) >= 20


@pytest.mark.parametrize('path', CONFIGS, ids=os.path.basename)
def test_experiment_config_loads(path):
    cfg = load_config(path)
    assert cfg.algorithm.hidden == (128, 128) and cfg.algorithm.activation == 'tanh'
    # delta 0.01 (paper); DAPG takes its own code's step (mjrl step size 0.05: KL 0.025).
    max_kl = 0.025 if cfg.algorithm.name == 'dapg' else 0.01
    assert cfg.algorithm.gamma == 0.99 and cfg.algorithm.max_kl == max_kl


@pytest.mark.parametrize('path', CONFIGS, ids=os.path.basename)
def test_experiment_data_lies_inside_the_checkout(path):
    """A fresh clone must find (or be told how to make) every file a config reads."""
    cfg = load_config(path)
    for data in (cfg.guidance.path, cfg.guidance.checkpoint):
        if data:
            assert os.path.commonpath([ROOT, os.path.abspath(data)]) == ROOT, data


def test_missing_behavior_data_names_the_guide_that_makes_it():
    cfg = load_config(os.path.join(ROOT, 'config', 'experiments', 'mujoco_hopper_logo.yaml'))
    if os.path.exists(cfg.guidance.path):
        pytest.skip(f'{cfg.guidance.path} is present')
    guide = os.path.join(ROOT, 'data', 'mujoco_demos', 'README.md')
    with pytest.raises(DemonstrationError) as err:
        load_demonstration_set(cfg.guidance.path)
    assert str(err.value) == (f'{cfg.guidance.path}: no such demonstration file or bag '
                              f'({guide} says how to make it)')


# (delta_0 complete, delta_0 incomplete, alpha, K_delta, batch): paper, table "Hyperparameters"
PAPER = {'hopper': (0.01, 0.02, 0.95, 50, 20000), 'halfcheetah': (0.2, 0.1, 0.95, 50, 20000),
         'walker2d': (0.03, 0.05, 0.95, 50, 20000), 'idp': (0.2, 0.1, 0.9, 5, 5000)}
CENSORED_DIMS = {'hopper': 7, 'halfcheetah': 14, 'walker2d': 10, 'idp': 7}


@pytest.mark.parametrize('env', sorted(PAPER))
def test_logo_configs_match_paper_table(env):
    d0, d0c, alpha, k, batch = PAPER[env]
    full = load_config(os.path.join(ROOT, 'config', 'experiments', f'mujoco_{env}_logo.yaml'))
    cens = load_config(os.path.join(ROOT, 'config', 'experiments',
                                    f'mujoco_{env}_logo_censored.yaml'))
    for cfg, delta_0 in ((full, d0), (cens, d0c)):
        g = cfg.guidance
        got = (g.delta_0, g.alpha, g.k_delta, cfg.train.batch_size)
        assert got == (delta_0, alpha, k, batch)
    assert full.guidance.projection is None
    assert cens.guidance.projection == list(range(CENSORED_DIMS[env]))


ROBOT_CONFIGS = ['behavior_waypoint', 'logo_waypoint', 'logo_obstacle', 'trpo_waypoint']


@pytest.mark.parametrize('name', ROBOT_CONFIGS)
def test_robot_experiment_configs(name):
    register()
    cfg = load_config(str(config_dir() / 'experiments' / f'{name}.yaml'))
    assert cfg.env.id in ENV_IDS and cfg.env.id in gymnasium.registry
    assert cfg.env.task == ENV_IDS[cfg.env.id]['task']
    assert cfg.train.batch_size == 2048  # the paper's batch for the TurtleBot tasks
    if cfg.guidance.type == 'policy':
        assert os.path.isfile(cfg.guidance.checkpoint), cfg.guidance.checkpoint
    if name == 'behavior_waypoint':
        assert cfg.env.kwargs['reward'] == 'dense'
        assert cfg.env.id == 'logo_agent/KinematicWaypoint-v0'
        assert cfg.algorithm.name == 'trpo'
    if name == 'logo_obstacle':
        assert cfg.guidance.projection == [0, 1, 2]


def test_trainer_checkpoints_describe_the_robot_task(tmp_path):
    """The trainer records the env's action table and observation names in its checkpoints."""
    register()
    cfg = load_config(str(config_dir() / 'experiments' / 'behavior_waypoint.yaml'),
                      ['train.iterations=1', 'train.batch_size=64', 'train.eval_episodes=1',
                       'train.tensorboard=false', 'train.plot=false', 'train.progress=false'])
    trainer = Trainer(cfg, str(tmp_path / 'run'))
    try:
        trainer.run()
    finally:
        trainer.close()
    meta = load_checkpoint(tmp_path / 'run' / 'checkpoints' / 'latest.pt')['meta']
    assert meta['task'] == 'waypoint' and len(meta['action']['table']) == 15
    assert meta['observation']['names'] == ['dx_over_G', 'dy_over_G', 'heading_error']


def test_config_errors_name_key_and_file(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('train: {iterations: 2, batch_sise: 10}\n')
    with pytest.raises(ConfigError, match=r'train\.batch_sise: unknown key .*bad\.yaml'):
        load_config(str(bad))
    bad.write_text('algorithm: {max_kl: lots}\n')
    with pytest.raises(ConfigError, match=r'algorithm\.max_kl: must be a number.*bad\.yaml'):
        load_config(str(bad))
    bad.write_text('algorithm: {name: logo}\n')
    with pytest.raises(ConfigError, match=r'guidance\.type: .*needs guidance'):
        load_config(str(bad))
    bad.write_text('guidance: {type: policy}\n')
    with pytest.raises(ConfigError, match=r'guidance\.checkpoint: is required'):
        load_config(str(bad))
    with pytest.raises(ConfigError, match=r"--set 'train\.seed': expected key=value"):
        load_config(str(tmp_path / 'bad.yaml'), ['train.seed'])
