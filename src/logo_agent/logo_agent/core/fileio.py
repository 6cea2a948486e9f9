"""Atomic file writes: a reader sees the old file or the new one, never half of either.

Every file the package writes (checkpoints, policies, demonstrations, metrics, reports, plots)
goes through :func:`atomic_open`: the data is written to a temporary file in the target's
directory, flushed to disk, made world-readable (``mkstemp`` creates it 0600) and renamed over
the target with ``os.replace``. On any error the temporary file is removed and the target is
untouched.
"""
import contextlib
import hashlib
import json
import os
import tempfile
from typing import Any, IO, Iterator, Union

PathLike = Union[str, os.PathLike]


@contextlib.contextmanager
def atomic_open(path: PathLike, mode: str = 'wb') -> Iterator[IO]:
    """Open a temporary file that replaces ``path`` when the ``with`` block ends cleanly.

    ``mode`` is ``'wb'`` or ``'w'`` (UTF-8 text). Missing parent directories are created.
    """
    if mode not in ('wb', 'w'):
        raise ValueError(f'atomic_open: mode must be "wb" or "w", got {mode!r}')
    path = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(path))
    os.makedirs(directory, exist_ok=True)
    suffix = os.path.splitext(path)[1]
    fd, tmp = tempfile.mkstemp(prefix='.tmp-', suffix=suffix, dir=directory)
    try:
        kwargs = {'encoding': 'utf-8'} if mode == 'w' else {}
        with os.fdopen(fd, mode, **kwargs) as stream:
            yield stream
            stream.flush()
            os.fsync(stream.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_text(path: PathLike, text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    with atomic_open(path, 'w') as stream:
        stream.write(text)


def write_json(path: PathLike, data: Any, **dump_kwargs: Any) -> None:
    """Write ``data`` as JSON (one trailing newline) to ``path`` atomically."""
    dump_kwargs.setdefault('indent', 1)
    write_text(path, json.dumps(data, **dump_kwargs) + '\n')


def read_json(path: PathLike) -> Any:
    """Return the JSON in ``path``, or None when it is missing or unreadable."""
    try:
        with open(path, encoding='utf-8') as stream:
            return json.load(stream)
    except (OSError, ValueError):
        return None


def file_digest(path: PathLike) -> str:
    """Return the SHA-256 of a file's bytes (hex): a cache key that survives a copy or a clone.

    A modification time does not: a fresh checkout of committed run directories stamps every
    file anew, and would have every cached evaluation redone.
    """
    digest = hashlib.sha256()
    with open(path, 'rb') as f:
        for block in iter(lambda: f.read(1 << 20), b''):
            digest.update(block)
    return digest.hexdigest()
