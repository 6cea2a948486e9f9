"""An SB3 model.zip as pi_b: read without unpickling, SB3's own log pi_b, and LOGO learns from it.

Discrete on the kinematic waypoint task, Box on the delayed MuJoCo task.
"""
import json
import zipfile

import gymnasium
from logo_agent.algo.guidance import BehaviorPolicyCost, Projection
from logo_agent.cli import main
from logo_agent.core.checkpoint import load_checkpoint, policy_from_checkpoint
from logo_agent.core.sb3_policy import load_sb3_behavior, SB3PolicyError
import logo_agent.envs  # noqa: F401 - registers the ids
from logo_agent.training.rundir import read_metrics
import numpy as np
import pytest
from stable_baselines3 import PPO
import torch

WAYPOINT = '''
name: sb3_pi_b
env: {id: logo_agent/KinematicWaypoint-v0, kwargs: {reward: sparse}, num_envs: 2,
      task: waypoint}
algorithm: {name: logo, hidden: [16, 16]}
guidance: {type: policy, checkpoint: MODEL, delta_0: 0.2, k_delta: 5}
train: {iterations: 2, batch_size: 512, eval_episodes: 2, progress: false,
        tensorboard: false, plot: false, eval_worker: false}
'''
PENDULUM = '''
name: sb3_pi_b_box
env: {id: DelayedInvertedDoublePendulum-v5, eval_id: InvertedDoublePendulum-v5, num_envs: 2}
algorithm: {name: logo, hidden: [16, 16]}
guidance: {type: policy, checkpoint: MODEL, delta_0: 0.2}
train: {iterations: 1, batch_size: 200, eval_episodes: 1, progress: false,
        tensorboard: false, plot: false, eval_worker: false}
'''


@pytest.fixture(scope='module')
def waypoint_model(tmp_path_factory):
    """SB3 PPO, 3072 steps on the kinematic waypoint task's dense reward (argmax p ~ 0.7)."""
    path = tmp_path_factory.mktemp('sb3') / 'ppo_waypoint.zip'
    env = gymnasium.make('logo_agent/KinematicWaypoint-v0', reward='dense')
    model = PPO('MlpPolicy', env, n_steps=128, batch_size=64, n_epochs=10, learning_rate=3e-3,
                clip_range=0.4, seed=0, device='cpu',
                policy_kwargs={'net_arch': [32, 32], 'activation_fn': torch.nn.ReLU})
    model.learn(3072)
    model.save(path)
    return path


def _observations(n=256, seed=0):
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(-1, 1, n), rng.uniform(-1, 1, n),
                            rng.uniform(-np.pi, np.pi, n)]).astype(np.float32)


def test_the_safe_loader_gives_sb3s_own_log_probabilities(waypoint_model):
    space = gymnasium.spaces.Discrete(15)
    behavior, rms = load_sb3_behavior(str(waypoint_model), 3, space)
    cost = BehaviorPolicyCost(behavior, rms, Projection(None, 3))
    obs = _observations()
    actions = torch.as_tensor(np.random.default_rng(1).integers(0, 15, len(obs)))
    ours = cost.behavior_log_prob(obs, actions)
    # The reference: SB3's own PPO.load of the file this test wrote (so unpickling it is safe).
    reference = PPO.load(waypoint_model, device='cpu').policy
    with torch.no_grad():
        _, theirs, _ = reference.evaluate_actions(torch.as_tensor(obs), actions)
    # BehaviorPolicyCost clips log pi_b below at min_log_prob (-50), as for any pi_b.
    np.testing.assert_allclose(ours.numpy(), theirs.clamp_min(cost.min_log_prob).numpy(),
                               rtol=1e-6, atol=1e-6)
    assert (theirs > cost.min_log_prob).sum() > len(obs) // 2 and behavior.discrete


def _task_observations(n=256, seed=2):
    """Observations of the task's own states: episode starts and a few random steps on."""
    env = gymnasium.make('logo_agent/KinematicWaypoint-v0')
    rng = np.random.default_rng(seed)
    out = []
    try:
        for episode in range(n):
            obs, _ = env.reset(seed=seed * 1000 + episode)
            for _ in range(int(rng.integers(0, 20))):
                obs, _, term, trunc, _ = env.step(int(rng.integers(15)))
                if term or trunc:
                    obs, _ = env.reset()
            out.append(obs)
    finally:
        env.close()
    return np.asarray(out, dtype=np.float32)


def _closeness(behavior, checkpoint, obs):
    """Mean KL(pi || pi_b) and mean pi(argmax pi_b) over ``obs``, pi the checkpoint's."""
    with torch.no_grad():
        log_pb = behavior.distribution(torch.as_tensor(obs)).logits.log_softmax(-1)
        policy, rms = policy_from_checkpoint(load_checkpoint(str(checkpoint)))
        x = torch.as_tensor(rms.normalize(obs), dtype=torch.float32)
        log_p = policy.distribution(x).logits.log_softmax(-1)
    kl = (log_p.exp() * (log_p - log_pb)).sum(-1).mean().item()
    favourite = log_p.exp().gather(1, log_pb.argmax(-1, keepdim=True)).mean().item()
    return kl, favourite


def test_logo_learns_towards_an_sb3_behavior_policy(waypoint_model, tmp_path):
    config = tmp_path / 'logo.yaml'
    config.write_text(WAYPOINT.replace('MODEL', str(waypoint_model)))
    assert main(['train', str(config), '--run-dir', str(tmp_path / 'logo')]) == 0
    rows = read_metrics(str(tmp_path / 'logo'))
    assert len(rows) == 2 and all(r['guide_accepted'] == 1.0 for r in rows)
    # The same run without guidance (TRPO on the sparse reward, which is 0 nearly always).
    assert main(['train', str(config), '--run-dir', str(tmp_path / 'trpo'), '--set',
                 'algorithm.name=trpo', '--set', 'guidance.type=none']) == 0
    behavior, _ = load_sb3_behavior(str(waypoint_model), 3, gymnasium.spaces.Discrete(15))
    obs = _task_observations()
    kl, favourite = _closeness(behavior, tmp_path / 'logo' / 'checkpoints' / 'latest.pt', obs)
    kl_0, favourite_0 = _closeness(behavior, tmp_path / 'trpo' / 'checkpoints' / 'latest.pt',
                                   obs)
    # Measured on the task's states: KL 2.56 against 3.58 nats, pi(argmax pi_b) 0.104
    # against 0.063 (1/15 = 0.067).
    assert kl < kl_0 - 1.0 and favourite > 1.3 * favourite_0, (
        kl, kl_0, favourite, favourite_0)


def test_a_box_sb3_policy_guides_logo_on_mujoco(tmp_path):
    model = PPO('MlpPolicy', 'InvertedDoublePendulum-v5', n_steps=128, batch_size=64,
                n_epochs=1, seed=0, device='cpu', policy_kwargs={'net_arch': [16]})
    model.learn(128)
    model.save(tmp_path / 'ppo_idp.zip')
    space = gymnasium.spaces.Box(-1.0, 1.0, (1,), np.float32)
    behavior, rms = load_sb3_behavior(str(tmp_path / 'ppo_idp.zip'), 9, space)
    obs = np.random.default_rng(0).normal(size=(64, 9)).astype(np.float32)
    actions = torch.as_tensor(np.random.default_rng(1).uniform(-1, 1, (64, 1)),
                              dtype=torch.float32)
    ours = BehaviorPolicyCost(behavior, rms, Projection(None, 9)).behavior_log_prob(obs, actions)
    with torch.no_grad():
        _, theirs, _ = model.policy.evaluate_actions(torch.as_tensor(obs), actions)
    np.testing.assert_allclose(ours.numpy(), theirs.numpy(), rtol=1e-5, atol=1e-5)
    config = tmp_path / 'logo.yaml'
    config.write_text(PENDULUM.replace('MODEL', str(tmp_path / 'ppo_idp.zip')))
    assert main(['train', str(config), '--run-dir', str(tmp_path / 'run')]) == 0
    assert len(read_metrics(str(tmp_path / 'run'))) == 1


def test_a_model_with_pickled_parts_it_cannot_read_is_refused_in_one_line(
        waypoint_model, tmp_path, capsys):
    # A features extractor class can only be had by unpickling: refused, nothing unpickled.
    bad = tmp_path / 'custom.zip'
    with zipfile.ZipFile(waypoint_model) as src, zipfile.ZipFile(bad, 'w') as dst:
        for item in src.namelist():
            payload = src.read(item)
            if item == 'data':
                data = json.loads(payload)
                data['policy_kwargs']['features_extractor_class'] = "<class 'evil.Extractor'>"
                payload = json.dumps(data).encode()
            dst.writestr(item, payload)
    with pytest.raises(SB3PolicyError, match='features_extractor_class cannot be read'):
        load_sb3_behavior(str(bad), 3, gymnasium.spaces.Discrete(15))
    config = tmp_path / 'logo.yaml'
    config.write_text(WAYPOINT.replace('MODEL', str(waypoint_model)))
    assert main(['train', str(config), '--run-dir', str(tmp_path / 'r'), '--set',
                 'env.id=logo_agent/KinematicObstacle-v0', '--set', 'env.task=obstacle']) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith('logo train: error: guidance.checkpoint:') and '\n' not in err
    assert 'Box(9,)' in err
