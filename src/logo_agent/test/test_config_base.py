"""Experiment files that inherit from a ``base:`` file (logo_agent.core.config).

A child's mappings merge into its base's key by key, its other values (lists too) replace
the base's; guidance paths stay relative to the file that holds them; every error still
names the key and the file that gave it, in one line.
"""
from pathlib import Path
import textwrap

from logo_agent.core.config import ConfigError, load_config
import pytest

BASE = '''
name: shared
env: {id: logo_agent/KinematicWaypoint-v0, num_envs: 2, task: waypoint}
algorithm: {name: trpo, max_kl: 0.01, hidden: [64, 64]}
guidance: {type: none}
train: {iterations: 3, batch_size: 64, seed: 5}
'''


def write(directory: Path, name: str, text: str) -> Path:
    path = directory / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(text), encoding='utf-8')
    return path


def test_a_child_inherits_the_base_and_overrides_key_by_key(tmp_path):
    write(tmp_path, 'bases/shared.yaml', BASE)
    child = write(tmp_path, 'child.yaml', '''
        base: bases/shared.yaml
        name: child
        algorithm: {hidden: [32]}
        train: {iterations: 7}
    ''')
    cfg = load_config(str(child))
    assert cfg.name == 'child'
    assert cfg.algorithm.hidden == (32,)       # a list replaces the base's list
    assert cfg.algorithm.max_kl == 0.01         # the rest of the mapping is inherited
    assert (cfg.train.iterations, cfg.train.seed, cfg.train.batch_size) == (7, 5, 64)


def test_bases_chain_and_the_nearest_file_wins(tmp_path):
    write(tmp_path, 'a.yaml', BASE)
    write(tmp_path, 'b.yaml', 'base: a.yaml\ntrain: {seed: 6, iterations: 4}\n')
    child = write(tmp_path, 'c.yaml', 'base: b.yaml\ntrain: {seed: 7}\n')
    cfg = load_config(str(child))
    assert (cfg.train.seed, cfg.train.iterations, cfg.train.batch_size) == (7, 4, 64)


def test_set_overrides_apply_over_the_merged_files(tmp_path):
    write(tmp_path, 'a.yaml', BASE)
    child = write(tmp_path, 'c.yaml', 'base: a.yaml\ntrain: {seed: 7}\n')
    assert load_config(str(child), ['train.seed=9']).train.seed == 9


def test_guidance_paths_are_relative_to_the_file_that_holds_them(tmp_path):
    write(tmp_path, 'bases/shared.yaml', BASE + 'guidance: {type: none, path: demos.npz}\n')
    child = write(tmp_path, 'child.yaml', 'base: bases/shared.yaml\n')
    assert load_config(str(child)).guidance.path == str(tmp_path / 'bases' / 'demos.npz')
    child = write(tmp_path, 'child.yaml', 'base: bases/shared.yaml\n'
                                          'guidance: {path: mine.npz}\n')
    assert load_config(str(child)).guidance.path == str(tmp_path / 'mine.npz')


def one_line_error(path: Path, overrides=()) -> str:
    with pytest.raises(ConfigError) as err:
        load_config(str(path), list(overrides))
    text = str(err.value)
    assert '\n' not in text
    return text


def test_an_unknown_key_in_the_child_names_the_child(tmp_path):
    base = write(tmp_path, 'a.yaml', BASE)
    child = write(tmp_path, 'c.yaml', 'base: a.yaml\ntrain: {seeed: 7}\n')
    text = one_line_error(child)
    assert text.startswith('train.seeed: unknown key') and text.endswith(f'(in {child})')
    assert str(base) not in text


def test_a_bad_value_inherited_from_the_base_names_the_base_and_the_child(tmp_path):
    base = write(tmp_path, 'a.yaml', BASE.replace('max_kl: 0.01', 'max_kl: -1.0'))
    child = write(tmp_path, 'c.yaml', 'base: a.yaml\ntrain: {seed: 7}\n')
    assert one_line_error(child) == (f'algorithm.max_kl: must be > 0 (in {base}, the base of '
                                     f'{child})')


def test_a_bad_set_value_names_the_experiment_file(tmp_path):
    write(tmp_path, 'a.yaml', BASE)
    child = write(tmp_path, 'c.yaml', 'base: a.yaml\n')
    assert one_line_error(child, ['algorithm.max_kl=-1']) == (
        f'algorithm.max_kl: must be > 0 (in {child})')


def test_a_missing_base_is_named(tmp_path):
    child = write(tmp_path, 'c.yaml', 'base: bases/gone.yaml\n')
    text = one_line_error(child)
    assert text.startswith(f'base: no such config file {tmp_path / "bases" / "gone.yaml"}')
    assert str(child) in text


def test_a_base_that_is_not_a_path_is_refused(tmp_path):
    child = write(tmp_path, 'c.yaml', 'base: [a.yaml]\n')
    assert one_line_error(child).startswith('base: must be the path of another experiment '
                                            "file, got ['a.yaml']")


def test_a_cycle_of_bases_is_refused_in_one_line(tmp_path):
    write(tmp_path, 'a.yaml', 'base: b.yaml\n')
    write(tmp_path, 'b.yaml', 'base: c.yaml\n')
    child = write(tmp_path, 'c.yaml', 'base: a.yaml\n')
    text = one_line_error(child)
    assert 'inherit from each other (c.yaml -> a.yaml -> b.yaml -> c.yaml)' in text
    assert text.startswith(str(child))


def test_a_file_that_is_its_own_base_is_a_cycle(tmp_path):
    child = write(tmp_path, 'c.yaml', 'base: c.yaml\n')
    assert 'inherit from each other (c.yaml -> c.yaml)' in one_line_error(child)


def test_an_invalid_base_file_is_named(tmp_path):
    base = write(tmp_path, 'a.yaml', 'train: [\n')
    child = write(tmp_path, 'c.yaml', 'base: a.yaml\n')
    assert one_line_error(child).startswith(f'{base}: not valid YAML')


def test_a_key_no_file_sets_is_reported_in_the_experiment_file(tmp_path):
    write(tmp_path, 'a.yaml', BASE)
    child = write(tmp_path, 'c.yaml', 'base: a.yaml\nguidance: {type: demonstrations}\n')
    text = one_line_error(child)
    assert text.startswith('guidance.path: is required') and text.endswith(f'(in {child})')
