"""The docs' generated tables equal what their result files give (scripts/doc_tables.py)."""
import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location('doc_tables', ROOT / 'scripts' / 'doc_tables.py')
doc_tables = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(doc_tables)

DOCS = doc_tables.docs(ROOT)


def test_the_docs_hold_generated_tables():
    names = {p.relative_to(ROOT).as_posix() for p in DOCS}
    assert {'README.md', 'results/README.md'} <= names, sorted(names)


@pytest.mark.parametrize('path', DOCS, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_generated_block_equals_its_source(path):
    text = path.read_text(encoding='utf-8')
    _, changed = doc_tables.regenerate(text, ROOT)
    stale = [f'{path.relative_to(ROOT)}: block "{key}" differs from its source' for key in changed]
    assert not stale, '\n'.join(stale) + f'\nrun `{doc_tables.COMMAND}` and commit the docs'


def test_every_block_is_closed_and_named():
    for path in DOCS:
        text = path.read_text(encoding='utf-8')
        opened, closed = text.count('<!-- generated:'), text.count('<!-- end generated -->')
        matched = len(doc_tables.BLOCK.findall(text))
        assert opened == closed == matched, \
            f'{path.relative_to(ROOT)}: {opened} blocks opened, {closed} closed, {matched} paired'


def test_a_hand_edited_number_is_caught():
    key = 'targets results/summary.json'
    body = doc_tables.render(key, ROOT)
    edited = body.replace('100%', '99%', 1)
    assert edited != body
    text = f'<!-- generated: {key} -->\n{edited}<!-- end generated -->\n'
    new, changed = doc_tables.regenerate(text, ROOT)
    assert changed == [key] and body in new


def test_an_unknown_block_names_the_known_kinds():
    with pytest.raises(KeyError, match='sim-speed'):
        doc_tables.render('no-such-table results/summary.json', ROOT)


def test_a_missing_source_names_the_file():
    with pytest.raises(FileNotFoundError, match='nothing.json'):
        doc_tables.render('targets results/nothing.json', ROOT)
