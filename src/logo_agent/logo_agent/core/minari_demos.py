"""Minari datasets as demonstrations: ``guidance.path: minari:DATASET_ID``.

The dataset is a local one (``minari.load_dataset(id)`` under ``MINARI_DATASETS_PATH``,
default ``~/.minari/datasets``; nothing is downloaded: ``minari download ID`` first for a
remote one). Each episode of T steps gives T samples ``(observations[t], actions[t])``
(its last observation, after the last action, is no sample), and its last sample gets the
``terminals`` code of :mod:`logo_agent.core.demos`:

* 1 (terminated at the goal): ``terminations[-1]`` and ``infos['is_success'][-1]`` (the robot
  envs' info, recorded with ``DataCollector(record_infos=True)``);
* 2 (terminated otherwise): ``terminations[-1]`` without that success (a MuJoCo fall);
* 3 (ended without terminating): a truncation, or an episode the recording cut.

So the discriminator's absorbing states (``guidance.absorbing``) and ``guidance.demo_episodes:
reached`` work from Minari as from bags. ``guidance.projection`` censors the observations as
for any demonstrations. Observations must be a flat Box; actions Discrete or Box.
"""
from typing import Optional, Tuple

import gymnasium
import minari
import numpy as np

PREFIX = 'minari:'
TERMINAL_SUCCESS, TERMINAL_OTHER, TERMINAL_TRUNCATED = 1, 2, 3


class MinariError(ValueError):
    """A Minari dataset cannot serve as demonstrations (one-line message)."""


def dataset_id(path: str) -> Optional[str]:
    """Return the dataset id of a ``minari:ID`` path, else None."""
    return path[len(PREFIX):] if path.startswith(PREFIX) else None


def load_minari(dataset: str) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return observations (N, d) float64, actions and terminals codes (N,) int8."""
    try:
        data = minari.load_dataset(dataset, download=False)
    except Exception as err:  # noqa: B902 - minari raises several kinds for a missing id
        first = ' '.join(str(err).split())[:160] or type(err).__name__
        raise MinariError(f'{PREFIX}{dataset}: no readable local Minari dataset ({first}); '
                          '`minari list local` shows what MINARI_DATASETS_PATH holds') from None
    obs_space, act_space = data.observation_space, data.action_space
    if not isinstance(obs_space, gymnasium.spaces.Box):
        raise MinariError(f'{PREFIX}{dataset}: observations are {obs_space}, not a Box')
    if not isinstance(act_space, (gymnasium.spaces.Box, gymnasium.spaces.Discrete)):
        raise MinariError(f'{PREFIX}{dataset}: actions are {act_space}, not Discrete or Box')
    observations, actions, terminals = [], [], []
    for episode in data.iterate_episodes():
        steps = len(episode.actions)
        if steps == 0:
            continue
        observations.append(np.asarray(episode.observations[:steps], np.float64)
                            .reshape(steps, -1))
        actions.append(np.asarray(episode.actions))
        codes = np.zeros(steps, dtype=np.int8)
        if bool(episode.terminations[-1]):
            success = (episode.infos or {}).get('is_success')
            reached = success is not None and bool(np.asarray(success)[-1])
            codes[-1] = TERMINAL_SUCCESS if reached else TERMINAL_OTHER
        else:
            codes[-1] = TERMINAL_TRUNCATED
        terminals.append(codes)
    if not observations:
        raise MinariError(f'{PREFIX}{dataset}: the dataset holds no steps')
    return np.concatenate(observations), np.concatenate(actions), np.concatenate(terminals)
