"""The trainer's rollout collector and its public API, in-process (no ROS graph).

The collector sends every split-step env (robot envs) its action before finishing any step;
for in-process envs that must give exactly the batch of stepping the envs in turn, which is
what :func:`sequential_collect` (the collector before it stepped robots concurrently) does.
"""
import math

import gymnasium
from logo_agent.core.checkpoint import load_checkpoint
from logo_agent.core.config import load_config
from logo_agent.core.policies import Policy, RunningMeanStd
from logo_agent.envs import register_all
from logo_agent.envs.vector import InProcessEnvs
from logo_agent.training.rollout import (ActionSampler, collect_steps, env_seeds,
                                         split_step_env, VectorRollout)
from logo_agent.training.rundir import read_metrics, TrainError
from logo_agent.training.trainer import Trainer
import numpy as np
import pytest
import torch


# Short episodes that both end by reaching the waypoint (terminated) and by time (truncated)
# within a few dozen random steps.
SHORT = {'episode_seconds': 3.0, 'waypoint_y': 0.2, 'waypoint_x_range': [-0.2, 0.2],
         'goal_tolerance': 0.1, 'boundary': 0.4}


def sequential_collect(rollout, policy, rms, steps_per_env, generator):
    """Step each env in turn with its plain ``step`` (the trainer's loop before concurrency)."""
    n, dtype = len(rollout.envs), next(policy.parameters()).dtype
    raw = np.zeros((steps_per_env, n) + rollout.obs.shape[1:])
    raw_next = np.zeros_like(raw)
    rewards = np.zeros((steps_per_env, n))
    term = np.zeros((steps_per_env, n), dtype=bool)
    trunc = np.zeros((steps_per_env, n), dtype=bool)
    acts, finished, successes = [], [], []
    sampler = ActionSampler(policy, rms)
    for t in range(steps_per_env):
        raw[t] = rollout.obs
        a = sampler.sample(rollout.obs, generator)
        acts.append(torch.as_tensor(a))
        for i, env in enumerate(rollout.envs):
            env_a = int(a[i]) if rollout.discrete else np.clip(
                a[i], rollout.space.low, rollout.space.high)
            obs, r, te, tr, info = env.step(env_a)
            rewards[t, i], term[t, i], trunc[t, i] = r, te, tr
            raw_next[t, i] = obs
            rollout.episode_return[i] += r
            if te or tr:
                finished.append(float(rollout.episode_return[i]))
                if 'is_success' in info:
                    successes.append(float(info['is_success']))
                rollout.episode_return[i] = 0.0
                obs, _ = env.reset()
            rollout.obs[i] = obs
    trunc[-1] |= ~term[-1]
    with torch.no_grad():  # log pi(a|s) step by step, on each step's own rows
        logps = torch.stack([policy.log_prob(torch.as_tensor(rms.normalize(raw[t]), dtype=dtype),
                                             acts[t]) for t in range(steps_per_env)])
    return (raw, raw_next, rewards, term, trunc, torch.stack(acts), logps, finished, successes)


def _policy_and_normaliser(rollout):
    """Return a small seeded policy for the rollout's spaces and a normaliser fit to N(0, 1)."""
    obs_dim = rollout.obs.shape[1]
    n_out = int(rollout.space.n) if rollout.discrete else int(rollout.space.shape[0])
    torch.manual_seed(3)
    policy = Policy(obs_dim, n_out, rollout.discrete, (16, 16), log_std_init=-0.5)
    rms = RunningMeanStd(obs_dim)
    rms.update(np.random.default_rng(0).normal(size=(50, obs_dim)))
    return policy, rms


@pytest.mark.parametrize('workers', [0, 2])
@pytest.mark.parametrize('env_id, kwargs, split', [
    ('logo_agent/KinematicWaypoint-v0', {'task_overrides': SHORT}, True),
    ('logo_agent/BulletWaypoint-v0', {'task_overrides': SHORT}, True),
    ('logo_agent/BulletObstacle-v0', {'task_overrides': {'episode_seconds': 2.0}}, True),
    ('CartPole-v1', {}, False),
    ('Pendulum-v1', {'max_episode_steps': 30}, False),
    ('DelayedInvertedDoublePendulum-v5', {}, False),
])
def test_collect_is_bit_identical_to_stepping_the_envs_in_turn(env_id, kwargs, split, workers):
    # workers=0: the envs in this process (robot envs step concurrently); workers=2: three
    # envs over two worker processes. Either way the batch is the reference loop's.
    register_all()
    fast = VectorRollout(env_id, kwargs, 3, seed=11, workers=workers)
    ref = VectorRollout(env_id, kwargs, 3, seed=11, concurrent=False)
    try:
        if workers:
            assert fast.envs == [] and len(fast.vec.processes) == 2
        else:
            assert [s is not None for s in fast.split] == [split] * 3
            # PyBullet robots in this process share one physics world (stepped together).
            assert fast.vec.shared_physics == env_id.startswith('logo_agent/Bullet')
        assert ref.split == [None] * 3 and not ref.vec.shared_physics
        policy, rms = _policy_and_normaliser(fast)
        gen_fast, gen_ref = torch.Generator().manual_seed(7), torch.Generator().manual_seed(7)
        ended = {'terminated': 0, 'truncated': 0}
        for it in range(3):  # episodes run on across iterations, then fresh ones
            if it == 2:
                fast.reseed(500)
                ref.reseed(500)
            batch, finished, extra = fast.collect(policy, rms, 40, gen_fast)
            raw, raw_next, rewards, term, trunc, acts, logps, fin_ref, succ = \
                sequential_collect(ref, policy, rms, 40, gen_ref)
            np.testing.assert_array_equal(batch.raw_obs, raw)
            assert torch.equal(batch.obs, torch.as_tensor(rms.normalize(raw),
                                                          dtype=batch.obs.dtype))
            assert torch.equal(batch.next_obs, torch.as_tensor(rms.normalize(raw_next),
                                                               dtype=batch.next_obs.dtype))
            assert torch.equal(batch.actions, acts)
            # The batch's log-probabilities come from one pass over it (the update's own
            # numbers): equal to the step-by-step ones up to the float rounding of a
            # different batch shape.
            assert batch.log_probs.dtype == logps.dtype
            torch.testing.assert_close(batch.log_probs, logps, rtol=0, atol=1e-5)
            assert torch.equal(batch.rewards, torch.as_tensor(rewards,
                                                              dtype=batch.rewards.dtype))
            assert torch.equal(batch.terminated, torch.as_tensor(term))
            assert torch.equal(batch.truncated, torch.as_tensor(trunc))
            assert finished == fin_ref
            np.testing.assert_array_equal(fast.episode_return, ref.episode_return)
            expect = float(np.mean(succ)) if succ else math.nan
            assert extra['train_success_rate'] == pytest.approx(expect, nan_ok=True)
            ended['terminated'] += int(term[:-1].sum())
            ended['truncated'] += int(trunc[:-1].sum())  # the env's own, not the batch cut
        np.testing.assert_array_equal(fast.obs, ref.obs)
        assert sum(ended.values()) > 0  # resets happened inside the compared batches
        if env_id in ('logo_agent/KinematicWaypoint-v0', 'Pendulum-v1'):
            assert ended['truncated'] > 0  # the final observation of a truncation compared
    finally:
        fast.close()
        ref.close()


@pytest.mark.parametrize('env_id, kwargs', [
    ('DelayedInvertedDoublePendulum-v5', {}),
    ('logo_agent/KinematicWaypoint-v0', {'task_overrides': SHORT}),
    ('logo_agent/BulletObstacle-v0', {'task_overrides': {'episode_seconds': 2.0}}),
])
def test_workers_collecting_whole_shares_give_each_share_collected_here(env_id, kwargs):
    # Five envs over this process and two workers (shares of 1, 2 and 2 envs), each worker
    # collecting its whole share with its own policy copy and one action stream per env.
    # The reference collects each share in this process with the same per-env streams.
    register_all()
    n, seed, steps = 5, 11, 40
    fast = VectorRollout(env_id, kwargs, n, seed=seed, workers=2, collect_in_workers=True)
    bounds = fast.vec.bounds
    shares = list(zip(bounds[:-1], bounds[1:]))
    refs = [InProcessEnvs(env_id, kwargs, hi - lo) for lo, hi in shares]
    try:
        assert [hi - lo for lo, hi in shares] == [1, 2, 2] and len(fast.vec.processes) == 2
        policy, rms = _policy_and_normaliser(fast)
        gen_fast, gen_ref = torch.Generator().manual_seed(7), torch.Generator().manual_seed(7)
        state = [(ref.reset([seed + lo + j for j in range(hi - lo)]), np.zeros(hi - lo))
                 for ref, (lo, hi) in zip(refs, shares)]
        ended = 0
        for it in range(2):   # the second batch goes on from where the first stopped
            batch, finished, _ = fast.collect(policy, rms, steps, gen_fast)
            seeds = env_seeds(gen_ref, n)
            parts = []
            for p, (ref, (lo, hi)) in enumerate(zip(refs, shares)):
                gens = [torch.Generator().manual_seed(s) for s in seeds[lo:hi]]
                part = collect_steps(ref, state[p][0], state[p][1], policy, rms, steps, gens)
                state[p] = (part.obs, part.episode_return)
                parts.append(part)
            np.testing.assert_array_equal(batch.raw_obs,
                                          np.concatenate([p.raw_obs for p in parts], 1))
            for name, field in (('actions', 'actions'), ('rewards', 'rewards'),
                                ('terminated', 'terminated')):
                np.testing.assert_array_equal(
                    getattr(batch, name).numpy(),
                    np.concatenate([getattr(p, field) for p in parts], 1).astype(
                        getattr(batch, name).numpy().dtype))
            trunc = np.concatenate([p.truncated for p in parts], 1)
            trunc[-1] |= ~batch.terminated.numpy()[-1]
            np.testing.assert_array_equal(batch.truncated.numpy(), trunc)
            # Episodes that ended, by step then env (global index), as one vector would list
            # them.
            events = sorted((t, lo + i, r) for p, (lo, _) in zip(parts, shares)
                            for t, i, r in p.ended)
            assert finished == [r for _, _, r in events]
            np.testing.assert_array_equal(fast.obs, np.concatenate([p.obs for p in parts]))
            np.testing.assert_array_equal(fast.episode_return,
                                          np.concatenate([p.episode_return for p in parts]))
            ended += len(events)
        assert ended > 0   # resets happened inside the compared batches
    finally:
        fast.close()
        for ref in refs:
            ref.close()


def test_collecting_in_workers_needs_workers():
    with pytest.raises(ValueError, match='needs workers >= 1'):
        VectorRollout('CartPole-v1', {}, 2, seed=0, collect_in_workers=True)


def test_robot_envs_get_every_command_before_any_reply_is_awaited(record_backend_calls):
    register_all()
    rollout = VectorRollout('logo_agent/KinematicWaypoint-v0', {'task_overrides': SHORT}, 3,
                            seed=0)
    events = []
    record_backend_calls(rollout, events)  # the real simulator backends; calls only logged
    try:
        torch.manual_seed(0)
        policy = Policy(3, 15, True, (16, 16))
        batch, finished, _ = rollout.collect(policy, RunningMeanStd(3), 30,
                                             torch.Generator().manual_seed(0))
    finally:
        rollout.close()
    assert batch.size == 90 and finished  # episodes ended (resets in between)
    round_ = [('send', i) for i in range(3)] + [('receive', i) for i in range(3)]
    assert events == round_ * 30


def test_robots_of_a_shared_physics_world_step_only_together():
    envs = InProcessEnvs('logo_agent/BulletWaypoint-v0', {}, 2)
    try:
        envs.reset([0, 1])
        first, second = envs.split
        first.send_action(0)
        with pytest.raises(RuntimeError, match=r'robots \[1\] .* sent no command'):
            first.finish_step()
        second.send_action(0)
        first.finish_step()
        with pytest.raises(RuntimeError, match=r'robots \[1\] .* had not received'):
            first.send_action(0)
        assert second.finish_step()[4]['steps'] == 1
    finally:
        envs.close()


def test_envs_under_other_wrappers_keep_the_plain_step():
    register_all()
    plain = gymnasium.make('logo_agent/KinematicWaypoint-v0')
    limited = gymnasium.make('logo_agent/KinematicWaypoint-v0', max_episode_steps=5)
    try:
        assert split_step_env(plain) is plain.unwrapped
        assert split_step_env(limited) is None  # TimeLimit changes what a step returns
        assert split_step_env(gymnasium.make('CartPole-v1')) is None  # no split step
    finally:
        plain.close()
        limited.close()


TRPO_WAYPOINT = '''
name: api
env: {id: logo_agent/KinematicWaypoint-v0, num_envs: 2}
algorithm: {name: trpo, hidden: [16, 16]}
train: {iterations: 5, batch_size: 64, eval_every: 2, eval_episodes: 1, checkpoint_every: 2,
        progress: false, tensorboard: false, plot: false}
'''


def _trainer(tmp_path, resume=False, eval_worker=True):
    path = tmp_path / 'api.yaml'
    path.write_text(TRPO_WAYPOINT.replace('plot: false', f'plot: false, eval_worker: '
                                          f'{str(eval_worker).lower()}'))
    register_all()
    return Trainer(load_config(str(path)), str(tmp_path / 'run'), resume=resume)


def test_run_stops_on_request_saves_and_continues(tmp_path):
    trainer = _trainer(tmp_path)
    rows = []
    try:
        # Stop asked after the third iteration: latest.pt held iteration 2, so run() saves 3.
        trainer.run(should_stop=lambda: len(rows) == 3, on_iteration=rows.append)
        assert [r['iteration'] for r in rows] == [0, 1, 2] and not trainer.finished
        assert trainer.checkpoint_iteration == 3
        latest = load_checkpoint(tmp_path / 'run' / 'checkpoints' / 'latest.pt')
        assert latest['trainer']['iteration'] == 3 and latest['meta']['stopped'] is True
        assert latest['trainer']['env_steps'] == 3 * 64
        trainer.run(on_iteration=rows.append)  # the same trainer carries on to the end
        assert [r['iteration'] for r in rows] == [0, 1, 2, 3, 4] and trainer.finished
        with pytest.raises(TrainError, match='all 5 iterations are done'):
            trainer.iterate()
    finally:
        trainer.close()
    assert [int(r['iteration']) for r in read_metrics(str(tmp_path / 'run'))] == list(range(5))
    wall = [r['wall_time'] for r in read_metrics(str(tmp_path / 'run'))]
    assert wall == sorted(wall)


def test_iterate_restore_and_an_interrupted_iteration(tmp_path):
    trainer = _trainer(tmp_path, eval_worker=False)  # evaluates in this process
    try:
        rows = [trainer.iterate() for _ in range(2)]
        saved = {k: v.clone() for k, v in trainer.learner.policy.state_dict().items()}
        rows.append(trainer.iterate())
        assert [r['iteration'] for r in rows] == [0, 1, 2]
        assert trainer.iteration == 3 and trainer.checkpoint_iteration == 2

        def lost(action):
            raise RuntimeError('robot lost')

        eval_step = trainer.eval_env.step
        trainer.eval_env.step = lost  # iteration 3 evaluates (eval_every 2): it dies there
        with pytest.raises(RuntimeError, match='robot lost'):
            trainer.iterate()
        trainer.eval_env.step = eval_step
        assert trainer.interrupted_iteration == 3
        with pytest.raises(TrainError, match='iteration 3 was interrupted'):
            trainer.iterate()
        with pytest.raises(TrainError, match='iteration 3 was interrupted'):
            trainer.save_checkpoint('latest')
        assert trainer.save_if_unsaved() is None
        trainer.restore()  # back to latest.pt: iteration 2, its policy, its metrics rows
        assert trainer.interrupted_iteration is None and trainer.iteration == 2
        assert trainer.env_steps == 2 * 64
        for key, value in trainer.learner.policy.state_dict().items():
            assert torch.equal(value, saved[key])
        assert [int(r['iteration']) for r in read_metrics(trainer.run_dir)] == [0, 1]
        assert trainer.iterate()['iteration'] == 2
    finally:
        trainer.close()
    resumed = _trainer(tmp_path, resume=True)  # latest.pt: 2 iterations (3 was not saved)
    try:
        assert resumed.iteration == 2 and resumed.checkpoint_iteration == 2
        resumed.run()
        assert resumed.finished
    finally:
        resumed.close()
    assert [int(r['iteration']) for r in read_metrics(str(tmp_path / 'run'))] == list(range(5))


def test_metrics_rows_carry_the_training_episodes_success_and_collision_rates(tmp_path):
    path = tmp_path / 'short.yaml'
    path.write_text(TRPO_WAYPOINT.replace(
        'num_envs: 2}', 'num_envs: 2, kwargs: {task_overrides: ' + repr(SHORT) + '}}'))
    register_all()
    trainer = Trainer(load_config(str(path)), str(tmp_path / 'run'))
    try:
        trainer.run()
    finally:
        trainer.close()
    rows = read_metrics(str(tmp_path / 'run'))
    ended = [r for r in rows if r['train_episodes'] > 0]
    assert ended, 'no episode ended: the test is void'
    for r in rows:
        if r['train_episodes'] > 0:
            assert 0.0 <= r['train_success_rate'] <= 1.0
            assert r['train_collision_rate'] == 0.0  # no obstacle in the waypoint world
        else:
            assert math.isnan(r['train_success_rate'])


def _sampled_policy(discrete, dtype=torch.float32):
    """Return a policy with far-from-uniform probabilities (or noise), and a normaliser."""
    torch.manual_seed(5)
    policy = Policy(4, 6 if discrete else 3, discrete, hidden=(16, 16)).to(dtype)
    with torch.no_grad():
        for p in policy.parameters():
            p.add_(0.8 * torch.randn_like(p))
        if discrete:
            policy.net[-1].bias[0] = -1e4   # probability 0 (in float64 too)
            policy.net[-1].bias[-1] = -1e4
        else:
            policy.log_std.copy_(torch.tensor([-1.0, 0.0, 0.5]))
    rms = RunningMeanStd(4)
    rms.update(np.random.default_rng(1).normal(2.0, 3.0, size=(100, 4)))
    return policy, rms


@pytest.mark.parametrize('discrete', [True, False])
def test_the_rollouts_numpy_sampler_draws_from_the_policys_distribution(discrete):
    policy, rms = _sampled_policy(discrete)
    raw = np.array([[1.0, -2.0, 4.0, 0.5], [3.0, 0.0, -1.0, 2.0]])
    n = 20000
    obs = np.repeat(raw, n, axis=0)
    actions = ActionSampler(policy, rms).sample(obs, torch.Generator().manual_seed(3))
    x = torch.as_tensor(rms.normalize(raw), dtype=torch.float32)
    with torch.no_grad():
        out = policy.net(x).double().numpy()
    for row in range(2):
        drawn = actions[row * n:(row + 1) * n]
        if discrete:
            assert drawn.dtype == np.int64 and drawn.shape == (n,)
            p = np.exp(out[row] - out[row].max())
            p /= p.sum()
            freq = np.bincount(drawn, minlength=6) / n
            assert freq[0] == 0 and freq[-1] == 0   # never an action of probability 0
            assert np.all(np.abs(freq - p) <= 4.5 * np.sqrt(p * (1 - p) / n) + 1e-12), (freq, p)
        else:
            assert drawn.dtype == np.float32 and drawn.shape == (n, 3)
            std = np.exp(policy.log_std.detach().double().numpy())
            assert np.all(np.abs(drawn.mean(0) - out[row]) <= 4.5 * std / np.sqrt(n))
            np.testing.assert_allclose(drawn.std(0), std, rtol=0.03)


@pytest.mark.parametrize('discrete', [True, False])
def test_the_rollouts_sampler_repeats_its_draws_and_each_env_follows_its_own_stream(discrete):
    policy, rms = _sampled_policy(discrete)
    obs = np.random.default_rng(2).normal(2.0, 3.0, size=(3, 4))
    sampler = ActionSampler(policy, rms)

    def draws(seeds, rows=slice(None), steps=50):
        gens = [torch.Generator().manual_seed(s) for s in seeds]
        return np.stack([sampler.sample(obs[rows], gens) for _ in range(steps)])

    together = draws([10, 11, 12])
    np.testing.assert_array_equal(together, draws([10, 11, 12]))
    for i, seed in enumerate((10, 11, 12)):   # env i alone, from its stream alone
        np.testing.assert_array_equal(together[:, i], draws([seed], slice(i, i + 1))[:, 0])
    assert not np.array_equal(together[:, 0], together[:, 1])
    one = [sampler.sample(obs, torch.Generator().manual_seed(4)) for _ in range(2)]
    np.testing.assert_array_equal(one[0], one[1])
    with pytest.raises(ValueError, match='one generator per row: got 2 for 3 rows'):
        sampler.sample(obs, [torch.Generator(), torch.Generator()])


@pytest.mark.parametrize('discrete', [True, False])
@pytest.mark.parametrize('per_env', [False, True])
def test_the_rollouts_sampler_draws_what_the_torch_policy_draws_from_the_same_stream(
        discrete, per_env):
    # The old rollouts drew with Policy.sample (torch.multinomial / torch.randn): the same
    # seeds give the same actions (exactly, barring a float32-rounding tie).
    policy, rms = _sampled_policy(discrete)
    obs = np.random.default_rng(3).normal(2.0, 3.0, size=(200, 3, 4))
    sampler = ActionSampler(policy, rms)

    def streams():
        return ([torch.Generator().manual_seed(20 + i) for i in range(3)] if per_env
                else torch.Generator().manual_seed(20))

    ours, theirs = streams(), streams()
    for x in obs:
        got = sampler.sample(x, ours)
        with torch.no_grad():
            want = policy.sample(torch.as_tensor(rms.normalize(x), dtype=torch.float32),
                                 generator=theirs).numpy()
        if discrete:
            np.testing.assert_array_equal(got, want)
        else:
            np.testing.assert_allclose(got, want, rtol=0, atol=2e-5)
