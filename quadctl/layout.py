"""Named layouts of the closed loop's vectors.

The compiled closed loop works on flat vectors: the augmented state ``z``
(plant states, controller states, running cost, the alive flag, the step
index), the outputs ``y`` of a sample (command, wrench, rotor speeds,
saturation flags, references, disturbance) and the scenario's numbers ``s``
(references, disturbances, bounds, cost weights).  A :class:`Layout` names
the blocks of one such vector; it is produced next to the expressions that
fill the vector (by the closed loop's builder), and every consumer (the
results, the campaigns, the costs) reads the vector through it, by name,
never by a numeric offset.

Examples
--------
>>> import numpy as np
>>> lay = Layout.of([("x", ("a", "b")), ("q", 1)], name="z")
>>> lay
Layout z: x (2), q (1)
>>> lay["x"], lay.index("q"), lay.size
(slice(0, 2, None), 2, 3)
>>> lay.take(np.arange(6.0).reshape(2, 3), "x").tolist()
[[0.0, 1.0], [3.0, 4.0]]
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

__all__ = ["Layout"]


class Layout:
    """The named blocks of a flat vector, in order.

    Build one with :meth:`of`; index it by block name for the block's
    ``slice``.  Equal layouts compare equal, so a compiled loop can check it
    is read with the layout it was built with.

    Attributes
    ----------
    name : str
        What the vector is (``"z"``, ``"y"``, ``"s"``...).
    blocks : tuple of (str, tuple of str)
        Block name and the names of its entries, in order.
    size : int
        Total number of entries.
    """

    __slots__ = ("name", "blocks", "size", "_slices", "_entries")

    def __init__(self, blocks: Sequence, name: str = ""):
        if not isinstance(name, str):
            raise TypeError(f"name must be a str, got {type(name).__name__}")
        out, slices, entries, off = [], {}, {}, 0
        for item in blocks:
            try:
                bname, spec = item
            except (TypeError, ValueError):
                raise TypeError(f"a block must be a (name, entries) pair, got {item!r}") from None
            if not isinstance(bname, str) or not bname:
                raise TypeError(f"a block name must be a non-empty str, got {bname!r}")
            if bname in slices:
                raise ValueError(f"block {bname!r} appears twice in layout {name!r}")
            if isinstance(spec, (int, np.integer)) and not isinstance(spec, bool):
                if spec < 0:
                    raise ValueError(f"block {bname!r}: size must be >= 0, got {spec}")
                names = (bname,) if spec == 1 else tuple(f"{bname}[{i}]" for i in range(spec))
            elif isinstance(spec, Iterable) and not isinstance(spec, (str, bytes)):
                names = tuple(spec)
                if not all(isinstance(n, str) for n in names):
                    raise TypeError(f"block {bname!r}: entry names must be str, got {names!r}")
            else:
                raise TypeError(f"block {bname!r}: give a size or entry names, got {spec!r}")
            slices[bname] = slice(off, off + len(names))
            for i, n in enumerate(names):
                entries.setdefault(n, off + i)
            out.append((bname, names))
            off += len(names)
        self.name = name
        self.blocks = tuple(out)
        self.size = off
        self._slices = slices
        self._entries = entries

    @classmethod
    def of(cls, blocks: Sequence, name: str = "") -> "Layout":
        """A layout from ``(block name, size or entry names)`` pairs, in order.

        Parameters
        ----------
        blocks : sequence of (str, int or sequence of str)
            A size gives entries ``name`` (size 1) or ``name[i]``.
        name : str
            What the vector is.

        Returns
        -------
        Layout
        """
        return cls(blocks, name)

    # -- reading -------------------------------------------------------------
    def __getitem__(self, block: str) -> slice:
        try:
            return self._slices[block]
        except KeyError:
            raise KeyError(f"layout {self.name!r} has no block {block!r}; its blocks are "
                           f"{list(self._slices)}") from None

    def __contains__(self, block) -> bool:
        return block in self._slices

    def __iter__(self):
        return iter(self._slices)

    def __len__(self) -> int:
        return len(self.blocks)

    def index(self, block: str) -> int:
        """The position of a block of one entry."""
        s = self[block]
        if s.stop - s.start != 1:
            raise ValueError(f"block {block!r} of layout {self.name!r} has {s.stop - s.start} "
                             f"entries; index() needs a block of one")
        return s.start

    def indices(self, block: str) -> np.ndarray:
        """The positions of a block's entries."""
        s = self[block]
        return np.arange(s.start, s.stop)

    def entry(self, name: str) -> int:
        """The position of an entry by its name (the first one of that name)."""
        try:
            return self._entries[name]
        except KeyError:
            raise KeyError(f"layout {self.name!r} has no entry {name!r}") from None

    def entries(self, block: str | None = None) -> tuple:
        """The entry names of a block, or of the whole vector."""
        if block is None:
            return tuple(n for _, names in self.blocks for n in names)
        return dict(self.blocks)[block] if block in self._slices else self[block]

    def take(self, array, block: str, axis: int = -1):
        """The block's part of ``array`` along ``axis`` (a view for a basic slice)."""
        a = np.asarray(array)
        idx = [slice(None)] * a.ndim
        idx[axis] = self[block]
        return a[tuple(idx)]

    def size_of(self, block: str) -> int:
        """The number of entries of a block."""
        s = self[block]
        return s.stop - s.start

    # -- comparisons and display --------------------------------------------
    def __eq__(self, other):
        return isinstance(other, Layout) and (self.name, self.blocks) == (other.name,
                                                                           other.blocks)

    def __hash__(self):
        return hash((self.name, self.blocks))

    def __repr__(self):
        inner = ", ".join(f"{b} ({len(n)})" for b, n in self.blocks)
        return f"Layout {self.name}: {inner}" if self.name else f"Layout: {inner}"
