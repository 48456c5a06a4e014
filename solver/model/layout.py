"""Named layouts of flat vectors (CasADi or NumPy): one ordered list of entries each.

A :class:`Layout` is built from ``Entry(name, size, unit, description)`` items in order; it
gives every entry's index (an int for size 1, a slice otherwise), the flat component
names, ``pack`` (named values -> NumPy vector), ``join`` (named CasADi pieces -> one column
in layout order), ``unpack`` (any indexable vector -> named pieces) and the documentation
table. Adding an entry is one line in the list; nothing else holds an offset.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from itertools import product
from types import SimpleNamespace
from typing import Any

import casadi as ca
import numpy as np


def components(pattern: str, *axes: str) -> tuple[str, ...]:
    """Flat component names: ``pattern`` formatted with every combination of one letter of
    each of ``axes``, the last varying fastest (``components("kinv_{}{}", "012345",
    "012345")``: row-major 6x6; ``components("theta_{}", "xyz")``: a vector)."""
    return tuple(pattern.format(*letters) for letters in product(*axes))


@dataclass(frozen=True)
class Entry:
    """One named piece of a vector: ``size`` components in ``unit``."""

    name: str
    size: int = 1
    unit: str = "-"
    description: str = ""
    components: tuple[str, ...] | None = None
    """Flat names of the components; default ``name`` (size 1) or ``name_0 .. name_{n-1}``."""

    def flat_names(self) -> tuple[str, ...]:
        if self.components is not None:
            if len(self.components) != self.size:
                raise ValueError(f"{self.name}: {len(self.components)} names for size {self.size}")
            return self.components
        if self.size == 1:
            return (self.name,)
        return tuple(f"{self.name}_{i}" for i in range(self.size))


class Layout:
    """An ordered, named layout of a flat vector."""

    def __init__(self, title: str, entries: Iterable[Entry]) -> None:
        self.title = title
        self.entries: tuple[Entry, ...] = tuple(entries)
        self._index: dict[str, int | slice] = {}
        offset = 0
        for e in self.entries:
            if e.name in self._index:
                raise ValueError(f"{title}: entry {e.name!r} given twice")
            if e.size < 1:
                raise ValueError(f"{title}: entry {e.name!r} has size {e.size}")
            self._index[e.name] = offset if e.size == 1 else slice(offset, offset + e.size)
            offset += e.size
        self.size = offset
        self.names: tuple[str, ...] = tuple(n for e in self.entries for n in e.flat_names())
        """One flat name per component, in vector order."""

    def __getitem__(self, name: str) -> int | slice:
        """Index of entry ``name`` (int for size 1, slice otherwise)."""
        return self._index[name]

    def __contains__(self, name: object) -> bool:
        return name in self._index

    def entry(self, name: str) -> Entry:
        return next(e for e in self.entries if e.name == name)

    def pack(self, values: Mapping[str, Any] | None = None, **more: Any) -> np.ndarray:
        """NumPy vector from named values (every entry required, no unknown names)."""
        given = {**(values or {}), **more}
        unknown = set(given) - set(self._index)
        missing = set(self._index) - set(given)
        if unknown or missing:
            raise ValueError(f"{self.title}: unknown {sorted(unknown)}, missing {sorted(missing)}")
        out = np.empty(self.size)
        for e in self.entries:
            piece = np.asarray(given[e.name], dtype=float).ravel()
            if piece.size != e.size:
                raise ValueError(f"{self.title}: {e.name} has {piece.size} values, not {e.size}")
            out[self._index[e.name]] = piece if e.size > 1 else piece[0]
        return out

    def join(self, values: Mapping[str, Any] | None = None, **more: Any) -> Any:
        """One CasADi column of named symbolic pieces, in layout order (every entry required)."""
        given = {**(values or {}), **more}
        unknown = set(given) - set(self._index)
        missing = set(self._index) - set(given)
        if unknown or missing:
            raise ValueError(f"{self.title}: unknown {sorted(unknown)}, missing {sorted(missing)}")
        return ca.vertcat(*(given[e.name] for e in self.entries))

    def unpack(self, vector: Any) -> SimpleNamespace:
        """Named pieces of ``vector`` (NumPy array, CasADi SX/MX/DM): ``v.name``."""
        return SimpleNamespace(**self.unpack_dict(vector))

    def unpack_dict(self, vector: Any) -> dict[str, Any]:
        """Named pieces of ``vector`` as a dict, in layout order."""
        return {name: vector[index] for name, index in self._index.items()}

    def as_dict(self, vector: np.ndarray) -> dict[str, float]:
        """Flat names -> floats of a numeric vector."""
        flat = np.asarray(vector, dtype=float).ravel()
        return {n: float(v) for n, v in zip(self.names, flat, strict=True)}

    def table(self) -> str:
        """reStructuredText table of the layout (index, name, unit, description)."""
        rows = []
        for e in self.entries:
            i = self._index[e.name]
            where = str(i) if isinstance(i, int) else f"{i.start}-{i.stop - 1}"
            rows.append((where, e.name, e.unit, e.description))
        heads = ("index", "name", "unit", "description")
        widths = [max(len(r[k]) for r in [heads, *rows]) for k in range(4)]
        rule = "  ".join("=" * w for w in widths)

        def line(r: tuple[str, ...]) -> str:
            return "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()

        return "\n".join([rule, line(heads), rule, *map(line, rows), rule])

    def document(self, doc: str | None) -> str:
        """``doc`` followed by the title and the table (for a module docstring)."""
        return f"{(doc or '').rstrip()}\n\n{self.title} (size {self.size}):\n\n{self.table()}\n"
