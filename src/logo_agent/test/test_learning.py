"""Learning smoke test: LOGO learns a tiny sparse task that TRPO does not, same budget, seeded.

SparseCorridor: a walker starts at 0 on a line; the goal is 25 steps to the left or to the
right (observed as a sign). Actions: left, stay, right. Reward +1 only on reaching the goal
(episode ends), 60-step time limit. A uniformly random policy essentially never reaches it, so
TRPO sees no reward; a sub-optimal behavior policy (88% towards the goal) guides LOGO.
"""
import dataclasses

import gymnasium
from logo_agent.core.checkpoint import make_meta, save_checkpoint
from logo_agent.core.config import (
    AlgoConfig, EnvConfig, ExperimentConfig, GuidanceConfig, TrainConfig,
)
from logo_agent.core.policies import Policy, RunningMeanStd
from logo_agent.training.rundir import read_metrics
from logo_agent.training.trainer import train
import numpy as np
import pytest
import torch


ENV_ID = 'TestSparseCorridor-v0'


class SparseCorridor(gymnasium.Env):
    action_table = [[-1.0, 0.0], [0.0, 0.0], [1.0, 0.0]]  # goes into checkpoint meta
    observation_names = ['x', 'goal_side']

    def __init__(self, distance: int = 25) -> None:
        self.distance = distance
        self.observation_space = gymnasium.spaces.Box(-2.0, 2.0, (2,), np.float64)
        self.action_space = gymnasium.spaces.Discrete(3)

    def _obs(self):
        return np.array([self.x / self.distance, float(self.side)])

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x = 0
        self.side = 1 if self.np_random.random() < 0.5 else -1
        return self._obs(), {}

    def step(self, action):
        self.x += int(action) - 1
        success = self.x * self.side >= self.distance
        return self._obs(), float(success), bool(success), False, {'is_success': success}


def behavior_checkpoint(path):
    """pi_b: logits (-c g, 0, c g) for goal side g: 88% towards the goal, 1.4% away."""
    pol = Policy(2, 3, True).double()
    with torch.no_grad():
        for p in pol.parameters():
            p.zero_()
        pol.net[0].weight[0, 1] = 5.0
        pol.net[2].weight[0, 0] = 5.0
        c = float(np.log(8.0))
        pol.net[4].weight[0, 0] = -c
        pol.net[4].weight[2, 0] = c
    save_checkpoint(path, pol, RunningMeanStd(2),
                    make_meta(ENV_ID, 2, {'type': 'discrete', 'n': 3, 'table': None}))


@pytest.fixture(scope='module', autouse=True)
def corridor_env():
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(ENV_ID, entry_point=SparseCorridor, max_episode_steps=60)
    yield


def config(tmp_path, algorithm, guidance):
    return ExperimentConfig(
        name=f'corridor_{algorithm}',
        env=EnvConfig(id=ENV_ID, num_envs=4),
        algorithm=AlgoConfig(name=algorithm, hidden=(32, 32)),
        guidance=guidance,
        train=TrainConfig(iterations=12, batch_size=1200, seed=3, eval_every=3,
                          eval_episodes=20, progress=False, tensorboard=False, plot=False))


def test_logo_learns_sparse_corridor_where_trpo_does_not(tmp_path):
    ckpt = tmp_path / 'behavior.pt'
    behavior_checkpoint(ckpt)
    logo_cfg = config(tmp_path, 'logo', GuidanceConfig(
        type='policy', checkpoint=str(ckpt), delta_0=0.05, alpha=0.9, k_delta=5))
    trpo_cfg = config(tmp_path, 'trpo', GuidanceConfig())
    logo = train(logo_cfg, str(tmp_path / 'logo'))
    trpo = train(trpo_cfg, str(tmp_path / 'trpo'))
    trpo_rows = read_metrics(str(tmp_path / 'trpo'))
    assert logo['eval_success_rate'] >= 0.9
    assert trpo['eval_success_rate'] <= 0.6
    # The premise: TRPO almost never saw the sparse reward in training. Measured (seed 3):
    # 6 rewarded episodes of ~240 with raw observations, 2 with the old running normaliser.
    rewarded = np.nansum([r['train_return'] * r['train_episodes'] for r in trpo_rows])
    episodes = sum(r['train_episodes'] for r in trpo_rows)
    assert rewarded <= 0.05 * episodes, (rewarded, episodes)
    logo_rows = read_metrics(str(tmp_path / 'logo'))
    assert len(logo_rows) == 12 and all(r['delta_k'] > 0 for r in logo_rows[:6])


def test_config_roundtrip_is_frozen():
    cfg = ExperimentConfig(guidance=GuidanceConfig(type='policy', checkpoint='x.pt'))
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.train.seed = 3  # type: ignore[misc]


def test_same_seed_same_run(tmp_path):
    ckpt = tmp_path / 'behavior.pt'
    behavior_checkpoint(ckpt)
    cfg = config(tmp_path, 'logo', GuidanceConfig(type='policy', checkpoint=str(ckpt),
                                                  delta_0=0.05))
    cfg = dataclasses.replace(cfg, train=dataclasses.replace(cfg.train, iterations=2,
                                                             eval_every=1))
    train(cfg, str(tmp_path / 'a'))
    train(cfg, str(tmp_path / 'b'))
    keys = ('env_steps', 'train_return', 'eval_return', 'improve_kl', 'guide_kl')
    rows_a, rows_b = read_metrics(str(tmp_path / 'a')), read_metrics(str(tmp_path / 'b'))
    assert [[r[k] for k in keys] for r in rows_a] == [[r[k] for k in keys] for r in rows_b]
    pa = torch.load(tmp_path / 'a' / 'checkpoints' / 'latest.pt', weights_only=True)['policy']
    pb = torch.load(tmp_path / 'b' / 'checkpoints' / 'latest.pt', weights_only=True)['policy']
    assert all(torch.equal(pa[k], pb[k]) for k in pa)
    meta = torch.load(tmp_path / 'a' / 'checkpoints' / 'best.pt', weights_only=True)['meta']
    assert meta['action'] == {'type': 'discrete', 'n': 3, 'table': SparseCorridor.action_table}
    assert meta['observation'] == {'dim': 2, 'names': ['x', 'goal_side']}


def behavior_demonstrations(path, episodes: int = 30, seed: int = 0):
    """Episodes of pi_b (88% towards the goal) as a demonstration .npz."""
    rng = np.random.default_rng(seed)
    env = SparseCorridor()
    obs_list, act_list, ends = [], [], []
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        for _ in range(60):
            u = rng.random()
            step = 1 if u < 0.88 else (0 if u < 0.986 else -1)  # towards, stay, away
            action = 1 + step * env.side
            obs_list.append(obs)
            act_list.append(action)
            obs, _, done, _, _ = env.step(action)
            ends.append(1 if done else 0)  # TERMINAL_SUCCESS: it reached the goal
            if done:
                break
    np.savez(path, observations=np.asarray(obs_list), actions=np.asarray(act_list),
             terminals=np.asarray(ends, dtype=np.int8))


@pytest.mark.parametrize('form, learns', [('neg_log_b', True), ('log_one_minus_b', False)])
def test_discriminator_cost_sign_where_termination_is_success(tmp_path, form, learns):
    """Episodes end on success here: C = -log B >= 0 learns, C = log(1 - B) <= 0 does not.

    Both without the absorbing state (see the pit test for it). The negative form pays a bonus
    for every step the episode lasts, so the guidance steers the policy away from the
    terminating goal (the reason the robot configs use ``neg_log_b``).

    Read off the training episodes, the stochastic policy LOGO optimises: with the bonus
    they all run to the 60-step limit and none reaches the goal (seeds 0-5 alike), while
    the argmax of that untrained policy may stumble onto it (40% of seed 3's final
    evaluation episodes on one CPU, 0% on another).
    """
    demos = tmp_path / 'demos.npz'
    behavior_demonstrations(demos)
    cfg = config(tmp_path, 'logo', GuidanceConfig(
        type='demonstrations', path=str(demos), delta_0=0.05, alpha=0.9, k_delta=5,
        discriminator_updates=20, discriminator_cost=form, absorbing=False))
    result = train(cfg, str(tmp_path / form))
    last = read_metrics(str(tmp_path / form))[-3:]
    reached = np.mean([r['train_return'] for r in last])  # sparse: the success rate
    if learns:
        assert result['eval_success_rate'] >= 0.9 and reached >= 0.7, (result, last)
    else:
        timeouts = cfg.train.batch_size // 60
        assert reached <= 0.05 and all(r['train_episodes'] == timeouts for r in last), last


PIT_ID = 'TestPitCorridor-v0'


class PitCorridor(SparseCorridor):
    """SparseCorridor with a pit 3 steps behind the start: stepping in ends the episode.

    A quick way out: with a positive per-step cost (C = -log B), 3 steps into the pit cost
    less than the demonstrators' ~28 to the goal, however demonstrator-like those are.
    """

    def step(self, action):
        obs, reward, terminated, truncated, info = super().step(action)
        fell = self.x * self.side <= -3
        info['is_failure'] = fell
        return obs, reward, terminated or fell, truncated, info


@pytest.fixture()
def pit_corridor():
    if PIT_ID not in gymnasium.registry:
        gymnasium.register(PIT_ID, entry_point=PitCorridor, max_episode_steps=60)
    yield


@pytest.mark.parametrize('absorbing, seeds', [(False, (0, 1, 2)), (True, (0, 1, 2, 3, 4, 5))])
def test_the_absorbing_state_removes_the_early_termination_bias(tmp_path, pit_corridor,
                                                                absorbing, seeds):
    """GAIL on the reward log B (C = -log B >= 0) alone, over several seeds.

    Without the absorbing states it learns to jump into the pit: its last batch holds ~360
    episodes of ~3 steps, and it never reaches the goal. With them (a terminated episode
    moves to s_a+ at the goal or s_a- elsewhere, whose costs B learns from how often each
    side ends there) no seed keeps jumping, and it walks to the goal as the demonstrations
    do: in 0.10-0.91 of its last batch's episodes per seed, 0.52 on average (seeds 0-5, 12
    iterations). A CPU's last-bit arithmetic moves single seeds (seed 3 reached the goal in
    a final evaluation on one machine, not on another), so the test holds the seeds' mean.
    """
    demos = tmp_path / 'demos.npz'
    behavior_demonstrations(demos)
    cfg = config(tmp_path, 'gail', GuidanceConfig(
        type='demonstrations', path=str(demos), discriminator_updates=20,
        discriminator_cost='neg_log_b', absorbing=absorbing))
    cfg = dataclasses.replace(cfg, env=dataclasses.replace(cfg.env, id=PIT_ID))
    lasts, evals = [], []
    for seed in seeds:
        run = dataclasses.replace(cfg, train=dataclasses.replace(cfg.train, seed=seed))
        result = train(run, str(tmp_path / f'gail{seed}'))
        lasts.append(read_metrics(str(tmp_path / f'gail{seed}'))[-1])
        evals.append(result['eval_success_rate'])
    episodes = [last['train_episodes'] for last in lasts]
    reached = np.mean([last['train_return'] for last in lasts])
    if absorbing:
        assert max(episodes) <= 30 and reached >= 0.25, (episodes, reached, evals)
    else:
        assert min(episodes) >= 240 and reached <= 0.02 and max(evals) == 0.0, (
            episodes, reached, evals)
