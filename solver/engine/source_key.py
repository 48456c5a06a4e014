"""The solver's source as one key: what a compiled library generated from it depends on.

``source_files()`` lists every Python, C and JSON file of the ``solver`` package (path
relative to it, in order, with its bytes); ``source_key()`` is the SHA-256 (hex) of them and
of CasADi's version. Any edit of the solver, or another CasADi, changes it, so a library
generated from the solver's functions can be found by this key without generating its C
first (``solver.engine.background_build``).
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterator
from functools import lru_cache
from pathlib import Path

SOURCE_SUFFIXES = (".py", ".c", ".json")
"""The solver's source files: Python, the steps library's C driver, its data tables."""


def source_files(root: Path | None = None) -> Iterator[tuple[str, bytes]]:
    """(path relative to ``root``, bytes) of each source file under ``root`` (default the
    ``solver`` package), in path order."""
    root = Path(__file__).resolve().parents[1] if root is None else root
    for path in sorted(p for p in root.rglob("*") if p.suffix in SOURCE_SUFFIXES):
        yield path.relative_to(root).as_posix(), path.read_bytes()


@lru_cache(maxsize=1)
def source_key() -> str:
    """SHA-256 (hex) of the solver's source files and CasADi's version."""
    import casadi as ca

    digest = hashlib.sha256()
    for name, data in source_files():
        digest.update(name.encode() + b"\0" + data + b"\0")
    digest.update(f"casadi=={ca.__version__}\0".encode())
    return digest.hexdigest()
