"""docs/ARCHITECTURE.md names every module of the three packages, under its package."""
from pathlib import Path
import re

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ('logo_agent', 'turtlebot_sim', 'demo_recorder')
DOC = ROOT / 'docs' / 'ARCHITECTURE.md'


def _modules(package):
    """Every module of ``package``, by its path inside ``src/<package>/`` (no tests)."""
    base = ROOT / 'src' / package
    return sorted(p.relative_to(base).as_posix() for p in base.rglob('*.py')
                  if 'test' not in p.relative_to(base).parts
                  and p.name not in ('setup.py', '__init__.py'))


def _section(package):
    """Return the text of ARCHITECTURE.md's ``### <package>`` section."""
    text = DOC.read_text(encoding='utf-8')
    match = re.search(rf'^### {package}\n(.*?)(?=^#{{2,3}} |\Z)', text, re.M | re.S)
    assert match, f'{DOC.relative_to(ROOT)}: no "### {package}" section'
    return match[1]


@pytest.mark.parametrize('package', PACKAGES)
def test_every_module_is_in_the_architecture_doc(package):
    section = _section(package)
    missing = [m for m in _modules(package) if f'`{m}`' not in section]
    assert not missing, (f'{DOC.relative_to(ROOT)}, "### {package}": no row for '
                         f'{", ".join(missing)}; add one per module')


@pytest.mark.parametrize('package', PACKAGES)
def test_the_architecture_doc_names_no_module_that_is_gone(package):
    section = _section(package)
    named = re.findall(r'^\| `([^`]+\.py)`', section, re.M)
    gone = sorted(set(named) - set(_modules(package)))
    assert not gone, f'{DOC.relative_to(ROOT)}, "### {package}": rows for missing modules {gone}'
