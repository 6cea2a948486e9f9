"""The baselines as their authors ran them, raw inputs unchanged, and switches the learner obeys.

Each test here fails when the learner ignores the setting it names: behavior cloning's std,
the observation clip, the line search, the BC normaliser freeze across a resume, DAPG's BC
step, the discriminator cost, GAIL's reward, and the hyperparameters the shipped configs
take from the paper's table and from the authors' code.
"""
import copy
import glob
import os
import pathlib

import gymnasium
from logo_agent.algo import logo as logo_module
from logo_agent.algo.logo import Batch, Learner
from logo_agent.algo.trpo import flat_params
from logo_agent.core.checkpoint import load_checkpoint
from logo_agent.core.config import (AlgoConfig, ExperimentConfig, from_dict, GuidanceConfig,
                                    load_config)
from logo_agent.core.policies import OBS_EPS, RunningMeanStd
from logo_agent.training.rollout import ActionSampler
from logo_agent.training.trainer import Trainer
import numpy as np
import pytest
import torch

ROOT = pathlib.Path(__file__).resolve().parents[3]
EXPERIMENTS = ROOT / 'config' / 'experiments'
# The LOGO authors' demonstration arrays (Hopper.npz, ...), where LOGO_OFFICIAL_DEMOS names
# their directory; else stand-ins of the same layout.
OFFICIAL = pathlib.Path(os.environ.get('LOGO_OFFICIAL_DEMOS') or ROOT / 'no-official-demos')


def _demos(tmp_path, task):
    """(path, observations, actions) of demonstrations for ``task`` (idp or hopper)."""
    if task == 'idp':
        data = np.load(ROOT / 'benchmarks' / 'results' / 'idp_behavior_demos.npz')
        obs, actions = data['observations'], data['actions']
    elif (OFFICIAL / 'Hopper.npz').is_file():
        data = np.load(OFFICIAL / 'Hopper.npz')
        obs, actions = data['observations'], data['actions']
    else:
        rng = np.random.default_rng(0)
        obs = rng.normal(size=(3000, 11))
        actions = np.tanh(obs[:, :3] + rng.normal(0.0, 0.3, size=(3000, 3)))
    path = tmp_path / f'{task}_demos.npz'
    np.savez(path, observations=obs, actions=actions)
    return path, obs, actions


ENVS = {'idp': ('DelayedInvertedDoublePendulum-v5', 'InvertedDoublePendulum-v5'),
        'hopper': ('SparseHopper-v5', 'Hopper-v5')}


def _bc_trainer(tmp_path, task, algorithm, **algo):
    path, obs, actions = _demos(tmp_path, task)
    env_id, eval_id = ENVS[task]
    cfg = from_dict(ExperimentConfig, {
        'env': {'id': env_id, 'eval_id': eval_id, 'num_envs': 2},
        'algorithm': dict({'name': algorithm, 'dtype': 'float64', 'bc_epochs': 5}, **algo),
        'guidance': {'type': 'demonstrations', 'path': str(path), 'absorbing': False},
        'train': {'iterations': 1, 'batch_size': 100, 'eval_episodes': 1, 'progress': False,
                  'tensorboard': False, 'plot': False}})
    return Trainer(cfg, str(tmp_path / f'{task}_{algorithm}')), obs, actions


def _fit_error(policy_state, obs, actions):
    """Mean squared error of a checkpoint's mean action on the demonstrations (raw inputs)."""
    w = [policy_state[f'net.{i}.weight'].numpy() for i in (0, 2, 4)]
    b = [policy_state[f'net.{i}.bias'].numpy() for i in (0, 2, 4)]
    h = np.tanh(obs @ w[0].T + b[0])
    h = np.tanh(h @ w[1].T + b[1])
    return float(np.mean((h @ w[2].T + b[2] - actions) ** 2))


@pytest.mark.parametrize('task', ['idp', 'hopper'])
def test_behavior_cloning_leaves_the_std_its_reference_sets(tmp_path, task):
    # BC and BC-TRPO: the LOGO authors' saved BC models keep std 1.0. DAPG: mjrl's BC sets the
    # std to the demonstrations' action spread. Both fit the mean.
    trainer, obs, actions = _bc_trainer(tmp_path, task, 'bc')
    try:
        trainer.iterate()
    finally:
        trainer.close()
    ckpt = load_checkpoint(tmp_path / f'{task}_bc' / 'checkpoints' / 'latest.pt')
    np.testing.assert_array_equal(ckpt['policy']['log_std'].exp().numpy(),
                                  np.ones(actions.shape[1]))
    zero = float(np.mean(actions ** 2))
    assert _fit_error(ckpt['policy'], obs, actions) < 0.5 * zero

    trainer, obs, actions = _bc_trainer(tmp_path, task, 'dapg')  # BC runs at setup
    try:
        path = trainer.save_checkpoint('after_bc', with_state=False)
    finally:
        trainer.close()
    ckpt = load_checkpoint(path)
    np.testing.assert_allclose(ckpt['policy']['log_std'].exp().numpy(), actions.std(axis=0),
                               rtol=1e-9)
    assert _fit_error(ckpt['policy'], obs, actions) < 0.5 * zero


def test_fitting_the_std_by_likelihood_is_its_own_setting(tmp_path):
    trainer, _, _ = _bc_trainer(tmp_path, 'hopper', 'bc', bc_std='fit')
    try:
        std = trainer.learner.policy.log_std.detach().exp().numpy()
    finally:
        trainer.close()
    assert np.all(std < 0.9)  # maximum likelihood shrinks it towards the residual


class BigObservationEnv(gymnasium.Env):
    """Observations up to +-30 (HalfCheetah's demonstrations reach 20.7); 12-step episodes."""

    observation_space = gymnasium.spaces.Box(-30.0, 30.0, (3,), np.float64)
    action_space = gymnasium.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self.np_random.uniform(-30, 30, 3), {}

    def step(self, action):
        self.t += 1
        return self.np_random.uniform(-30, 30, 3), 0.0, False, self.t >= 12, {}


gymnasium.register('test_baselines_reference/BigObservation-v0', entry_point=BigObservationEnv)


@pytest.mark.parametrize('obs_clip', [None, 10.0])
def test_with_normalisation_off_inputs_beyond_ten_reach_every_network_unchanged(
        tmp_path, obs_clip):
    rng = np.random.default_rng(2)
    demos = tmp_path / 'demos.npz'
    demo_obs = rng.uniform(-25, 25, size=(50, 3))
    np.savez(demos, observations=demo_obs, actions=rng.uniform(-1, 1, size=(50, 1)))
    cfg = from_dict(ExperimentConfig, {
        'env': {'id': 'test_baselines_reference/BigObservation-v0', 'num_envs': 2},
        'algorithm': {'name': 'logo', 'hidden': [8, 8], 'dtype': 'float64',
                      'normalize_obs': False, 'obs_clip': obs_clip},
        'guidance': {'type': 'demonstrations', 'path': str(demos), 'absorbing': False},
        'train': {'iterations': 1, 'batch_size': 48, 'eval_episodes': 1, 'progress': False,
                  'tensorboard': False, 'plot': False}})
    trainer = Trainer(cfg, str(tmp_path / 'run'))
    learner = trainer.learner
    seen = {name: [] for name in ('policy', 'value_reward', 'value_cost', 'discriminator')}
    nets = {'policy': learner.policy.net, 'value_reward': learner.value_reward.net,
            'value_cost': learner.value_cost.net, 'discriminator': learner.discriminator.net}
    for name, net in nets.items():
        net[0].register_forward_pre_hook(
            lambda _, args, name=name: seen[name].append(args[0][..., :3].detach().clone()))
    try:
        trainer.iterate()
        raw = trainer.rollout.obs
        sampler = ActionSampler(learner.policy, trainer.obs_rms)
        x = torch.as_tensor(trainer.obs_rms.normalize(raw))
        with torch.no_grad():
            torch_mean = learner.policy.net(x).numpy()
    finally:
        trainer.close()
    scale = 1.0 / np.sqrt(1.0 + OBS_EPS)
    bound = 30.0 * scale if obs_clip is None else obs_clip
    for name, inputs in seen.items():
        top = float(torch.cat([t.reshape(-1, 3) for t in inputs]).abs().max())
        assert 10.0 < top <= bound if obs_clip is None else top == obs_clip, name
    # The demonstrations' inputs to B: unchanged too (their +-25 extreme is among them).
    d_inputs = torch.cat([t.reshape(-1) for t in seen['discriminator']])
    extreme = demo_obs.reshape(-1)[np.argmax(np.abs(demo_obs))] * scale
    found = torch.isclose(d_inputs, torch.tensor(extreme, dtype=d_inputs.dtype), rtol=1e-12)
    assert bool(found.any()) == (obs_clip is None)
    # The rollout's numpy forward pass sees what the torch networks see.
    np.testing.assert_allclose(sampler._net.forward(raw), torch_mean, rtol=1e-9, atol=1e-12)


def _learner(algorithm, **algo):
    rng = np.random.default_rng(1)
    demos = (rng.normal(size=(64, 3)), rng.normal(size=(64, 2)))
    guidance = {'type': 'demonstrations', 'path': 'unused.npz', 'absorbing': False}
    guidance.update(algo.pop('guidance', {}))
    return Learner(3, 2, False, AlgoConfig(name=algorithm, hidden=(8, 8), dtype='float64',
                                           **algo),
                   GuidanceConfig(**guidance), RunningMeanStd(3), demonstrations=demos)


def _batch(learner, seed=0, t=32, n=4):
    rng = np.random.default_rng(seed)
    raw = rng.normal(size=(t, n, 3))
    obs = torch.as_tensor(raw)
    with torch.no_grad():
        actions = learner.policy.sample(obs)
        logp = learner.policy.log_prob(obs, actions)
    return Batch(obs, torch.roll(obs, -1, 0), raw, actions, logp,
                 torch.as_tensor(rng.normal(size=(t, n))),
                 torch.as_tensor(rng.random((t, n)) < 0.05), torch.zeros(t, n, dtype=torch.bool))


@pytest.mark.parametrize('algorithm', ['logo', 'trpo', 'bc_trpo', 'gail', 'pofd', 'dapg'])
@pytest.mark.parametrize('rule', ['ours', 'official'])
def test_every_step_uses_the_configured_line_search_and_its_backtrack(
        monkeypatch, algorithm, rule):
    calls = []
    real = logo_module.trust_region_step

    def spy(*args, **kwargs):
        calls.append((kwargs['rule'], kwargs['backtrack_coeff']))
        return real(*args, **kwargs)

    monkeypatch.setattr(logo_module, 'trust_region_step', spy)
    learner = _learner(algorithm, line_search=rule)
    learner.update(_batch(learner))
    expected = ('none' if algorithm == 'dapg' else rule, {'ours': 0.8, 'official': 0.5}[rule])
    assert calls and all(c == expected for c in calls), calls


def test_a_backtrack_coefficient_given_is_used_with_either_rule():
    assert AlgoConfig(line_search='official').line_search_backtrack == 0.5
    assert AlgoConfig(line_search='ours').line_search_backtrack == 0.8
    assert AlgoConfig(line_search='official', backtrack_coeff=0.8).line_search_backtrack == 0.8
    assert AlgoConfig(backtrack_coeff=0.5).line_search_backtrack == 0.5


def test_the_bc_normaliser_stays_frozen_across_a_resume(tmp_path):
    rng = np.random.default_rng(6)
    demos = tmp_path / 'demos.npz'
    demo_obs = rng.normal(0.3, 0.2, size=(200, 3))
    np.savez(demos, observations=demo_obs, actions=rng.uniform(-1, 1, size=(200, 1)))
    cfg = from_dict(ExperimentConfig, {
        'env': {'id': 'test_baselines_reference/BigObservation-v0', 'num_envs': 2},
        'algorithm': {'name': 'bc_trpo', 'hidden': [8, 8], 'bc_epochs': 2,
                      'normalize_obs': True},
        'guidance': {'type': 'demonstrations', 'path': str(demos)},
        'train': {'iterations': 3, 'batch_size': 48, 'eval_episodes': 1, 'progress': False,
                  'tensorboard': False, 'plot': False}})
    expected = RunningMeanStd(3)
    expected.update(demo_obs)
    run = str(tmp_path / 'run')
    trainer = Trainer(cfg, run)
    try:
        trainer.iterate()
    finally:
        trainer.close()
    trainer = Trainer(cfg, run, resume=True)
    try:
        assert trainer.iteration == 1
        trainer.iterate()  # the env's +-30 observations would move the statistics
        np.testing.assert_allclose(trainer.obs_rms.mean, expected.mean)
        np.testing.assert_allclose(trainer.obs_rms.var, expected.var)
    finally:
        trainer.close()


def test_dapg_starts_from_behavior_cloning():
    learner = _learner('dapg')
    before = flat_params(learner.policy).clone()
    stats = logo_module.ALGORITHMS['dapg'].setup(learner)
    assert 'bc_loss' in stats and not torch.equal(before, flat_params(learner.policy))
    np.testing.assert_allclose(learner.policy.log_std.detach().exp().numpy(),
                               learner.demos[1].std(axis=0), rtol=1e-9)
    assert learner.normalizer_frozen


def test_the_default_discriminator_cost_is_log_one_minus_b():
    torch.manual_seed(0)
    learner = _learner('logo')
    assert GuidanceConfig().discriminator_cost == 'log_one_minus_b'
    batch = _batch(learner)
    x, a = learner.discriminator_inputs(batch)
    with torch.no_grad():
        expected = torch.log1p(-torch.sigmoid(learner.discriminator.logits(x, a)))
    torch.testing.assert_close(learner.cost(batch).reshape(-1), expected.reshape(-1))


@pytest.mark.parametrize('algorithm, follows_reward', [('gail', False), ('pofd', True)])
def test_gail_learns_from_the_discriminator_reward_alone(algorithm, follows_reward):
    torch.manual_seed(1)
    learner = _learner(algorithm, pofd_lambda=0.1)
    twin = copy.deepcopy(learner)
    batch = _batch(learner)
    learner.update(batch._replace(rewards=torch.zeros_like(batch.rewards)))
    twin.update(batch._replace(rewards=100.0 * batch.rewards))
    same = torch.equal(flat_params(learner.policy), flat_params(twin.policy))
    assert same != follows_reward


# The paper (appendix "Implementation Details" and table "Hyperparameters"): 128x128 tanh
# networks, learning rate 3e-4, gamma 0.99, delta 0.01; (delta_0 complete, incomplete, alpha,
# K_delta, batch) per task. The authors' code (run_logo.py, core/trpo.py) for what the paper
# leaves out: damping 1e-2, 10 CG iterations, GAE lambda (tau) 0.95, value L2 1e-3 with 25
# L-BFGS iterations. DAPG: mjrl / hand_dapg's step (KL 0.025) and damping 1e-4.
TABLE = {'hopper': (0.01, 0.02, 0.95, 50, 20000), 'halfcheetah': (0.2, 0.1, 0.95, 50, 20000),
         'walker2d': (0.03, 0.05, 0.95, 50, 20000), 'idp': (0.2, 0.1, 0.9, 5, 5000),
         'waypoint': (0.01, None, 0.95, 5, 2048), 'obstacle': (0.008, None, 0.9, 5, 2048)}
AUTHORS = {'damping': 1e-2, 'cg_iters': 10, 'gae_lambda': 0.95, 'value_l2': 1e-3,
           'value_iters': 25}
DAPG = {'max_kl': 0.025, 'damping': 1e-4, 'cg_iters': 10, 'dapg_lambda_0': 0.01,
        'dapg_lambda_1': 0.95}


def _shipped():
    """Every shipped experiment; a bag recipe (``*_demos.yaml``) with the bag it needs."""
    paths = sorted(glob.glob(str(EXPERIMENTS / '*.yaml')))
    assert len(paths) > 40
    return [(os.path.basename(p)[:-5],
             load_config(p, ['guidance.path=bag'] if p.endswith('_demos.yaml') else []))
            for p in paths]


def test_the_shipped_configs_hold_the_papers_and_the_authors_hyperparameters():
    for name, cfg in _shipped():
        a, g = cfg.algorithm, cfg.guidance
        assert (a.hidden, a.activation, a.gamma) == ((128, 128), 'tanh', 0.99), name
        assert g.discriminator_lr == 3e-4, name
        assert a.obs_clip is None and a.normalize_obs is False, name
        reference = DAPG if a.name == 'dapg' else dict(AUTHORS, max_kl=0.01)
        for key, value in dict(AUTHORS, **reference).items():
            assert getattr(a, key) == value, (name, key)
        if a.name in ('bc', 'bc_trpo', 'dapg'):
            assert a.bc_std_mode == ('demonstrations' if a.name == 'dapg' else 'keep'), name
        mujoco = name.startswith('mujoco_')
        if g.type == 'demonstrations' or a.name == 'logo':
            assert g.discriminator_cost == ('log_one_minus_b' if mujoco else 'neg_log_b'), name
        task = name.split('_')[1] if mujoco else name.split('_')[-1]
        if a.name == 'logo' and task in TABLE and name != 'mujoco_idp_logo_official':
            d0, d0_censored, alpha, k_delta, batch = TABLE[task]
            delta_0 = d0_censored if g.projection is not None and mujoco else d0
            assert (g.delta_0, g.alpha, cfg.train.batch_size) == (delta_0, alpha, batch), name
            assert g.k_delta == k_delta, name


def test_the_paper_presets_dapg_runs_as_mjrl_does():
    from logo_agent.experiments.plan import METHODS
    overrides = [o.replace('{bags}', 'bags') for o in METHODS['waypoint']['dapg']]
    cfg = load_config(str(EXPERIMENTS / 'logo_waypoint.yaml'), overrides)
    for key, value in DAPG.items():
        assert getattr(cfg.algorithm, key) == value, key
    assert (cfg.algorithm.bc_epochs, cfg.algorithm.bc_batch_size) == (5, 32)
