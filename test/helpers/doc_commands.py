"""The shell commands of a Markdown file's indented code blocks, as the tests read the docs."""
from pathlib import Path
import shlex
from typing import List


def doc_commands(path: Path) -> List[List[str]]:
    """Return each command (as words) of ``path``'s indented code blocks.

    A line ending in a backslash continues on the next; a `` #`` comment is dropped.
    """
    commands, pending = [], ''
    for line in Path(path).read_text(encoding='utf-8').splitlines():
        if not line.startswith('    ') or not line.strip():
            pending = ''
            continue
        text = pending + line.strip()
        if text.endswith('\\'):
            pending = text[:-1] + ' '
            continue
        pending = ''
        words = shlex.split(text.split(' #')[0])
        if words:
            commands.append(words)
    return commands
