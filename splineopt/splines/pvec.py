"""Persistent (immutable, structurally shared) row arrays.

A trajectory with a million knots must be modifiable in constant time while the old trajectory stays
intact.  Copying its coefficient arrays would cost O(n), so the rows live in a trie with fan-out 64: a
modification copies the leaves it touches and the internal nodes on their paths (at most
``ceil(log64(n))`` lists of 64 references) and shares everything else with the original.

Reading one row walks the trie (a few list look-ups).  Reading many rows gathers only the leaves that hold
them; reading (nearly) all rows flattens the trie once into a contiguous array, cached on the instance.

Two flavours share the trie logic: :class:`PVec` holds numpy rows of a fixed shape, :class:`PObj` holds
Python objects (``None`` where unset), for sparse per-segment patches.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

_BITS = 6
_FAN = 1 << _BITS
_MASK = _FAN - 1


def _levels_for(n: int) -> int:
    """Number of internal levels above the leaves needed to hold ``n`` rows (at least one)."""
    levels = 1
    cap = _FAN * _FAN
    while cap < n:
        cap *= _FAN
        levels += 1
    return levels


class _Trie:
    """Shared path-copying logic; subclasses say what a leaf is."""

    __slots__ = ("_n", "_levels", "_root")

    def __init__(self, n: int, levels: int, root: list | None) -> None:
        self._n = n
        self._levels = levels
        self._root = root

    def __len__(self) -> int:
        return self._n

    # -- leaf hooks ---------------------------------------------------------------------------------
    def _empty_leaf(self) -> Any:  # pragma: no cover - overridden
        raise NotImplementedError

    def _copy_leaf(self, leaf: Any) -> Any:  # pragma: no cover - overridden
        raise NotImplementedError

    def _freeze_leaf(self, leaf: Any) -> Any:
        return leaf

    def _build_root(self) -> list:  # pragma: no cover - overridden
        raise NotImplementedError

    # -- trie walking -------------------------------------------------------------------------------
    def _root_list(self) -> list:
        if self._root is None:
            self._root = self._build_root()
        return self._root

    def _leaf(self, leaf_id: int) -> Any:
        node: Any = self._root_list()
        for level in range(self._levels - 1, -1, -1):
            if node is None:
                return None
            node = node[(leaf_id >> (_BITS * level)) & _MASK]
        return node

    def _path_to_leaf(self, new_root: list, b: int) -> tuple[list, int]:
        """Copy the internal nodes on the path to leaf ``b`` below ``new_root`` (itself a fresh copy);
        return the (copied) parent node and the leaf's slot in it."""
        node = new_root
        for level in range(self._levels - 1, 0, -1):
            slot = (b >> (_BITS * level)) & _MASK
            old = node[slot]
            child = [None] * _FAN if old is None else old.copy()
            node[slot] = child
            node = child
        return node, b & _MASK

    def _assoc(self, idx: Sequence[int], put) -> list:
        """Return a new root where, for every k in ``idx``, ``put(leaf, k & 63, j)`` wrote row j."""
        root = self._root_list()
        new_root = list(root)
        copied: dict[tuple[int, int], Any] = {}
        for j, k in enumerate(idx):
            leaf_id = k >> _BITS
            node = new_root
            for level in range(self._levels - 1, 0, -1):
                slot = (leaf_id >> (_BITS * level)) & _MASK
                key = (level, leaf_id >> (_BITS * level))
                child = copied.get(key)
                if child is None:
                    old = node[slot]
                    child = [None] * _FAN if old is None else list(old)
                    node[slot] = child
                    copied[key] = child
                node = child
            slot = leaf_id & _MASK
            key = (0, leaf_id)
            leaf = copied.get(key)
            if leaf is None:
                old = node[slot]
                leaf = self._empty_leaf() if old is None else self._copy_leaf(old)
                node[slot] = leaf
                copied[key] = leaf
            put(leaf, k & _MASK, j)
        for (level, _), node in copied.items():
            if level == 0:
                self._freeze_leaf(node)
        return new_root


class PVec(_Trie):
    """An immutable array of ``n`` rows of shape ``row_shape`` with O(log64 n) copy-on-write updates.

    Parameters
    ----------
    array : ndarray, shape (n, *row_shape)
        The initial rows.  The array is taken over (marked read-only), not copied.
    """

    __slots__ = ("_flat", "_row_shape", "_dtype")

    def __init__(self, array: np.ndarray) -> None:
        array = np.asarray(array)
        array.setflags(write=False)
        super().__init__(array.shape[0], _levels_for(array.shape[0]), None)
        self._flat: np.ndarray | None = array
        self._row_shape = array.shape[1:]
        self._dtype = array.dtype

    @classmethod
    def _from_root(cls, n: int, levels: int, root: list, row_shape: tuple, dtype: Any) -> PVec:
        obj = cls.__new__(cls)
        _Trie.__init__(obj, n, levels, root)
        obj._flat = None
        obj._row_shape = row_shape
        obj._dtype = dtype
        return obj

    @property
    def row_shape(self) -> tuple:
        return self._row_shape

    def _empty_leaf(self) -> np.ndarray:
        return np.zeros((_FAN,) + self._row_shape, dtype=self._dtype)

    def _copy_leaf(self, leaf: np.ndarray) -> np.ndarray:
        return leaf.copy()

    def _freeze_leaf(self, leaf: np.ndarray) -> np.ndarray:
        leaf.setflags(write=False)
        return leaf

    def _build_root(self) -> list:
        flat = self._flat
        n = self._n
        n_leaves = (n + _MASK) >> _BITS
        leaves: list[Any] = []
        for b in range(n_leaves):
            lo = b << _BITS
            hi = lo + _FAN
            if hi <= n:
                leaves.append(flat[lo:hi])
            else:
                pad = np.zeros((_FAN,) + self._row_shape, dtype=self._dtype)
                pad[: n - lo] = flat[lo:]
                pad.setflags(write=False)
                leaves.append(pad)
        nodes: list[Any] = leaves
        for _ in range(self._levels):
            nodes = [nodes[p : p + _FAN] + [None] * (_FAN - len(nodes[p : p + _FAN]))
                     for p in range(0, max(len(nodes), 1), _FAN)]
        return nodes[0]

    def row(self, k: int) -> np.ndarray:
        """Row ``k`` (a read-only view)."""
        if self._flat is not None:
            return self._flat[k]
        return self._leaf(k >> _BITS)[k & _MASK]

    def rows(self, start: int, stop: int) -> np.ndarray:
        """Rows ``start..stop-1`` as a new array (cheap for a short range)."""
        if self._flat is not None:
            return self._flat[start:stop]
        first, last = start >> _BITS, (stop - 1) >> _BITS
        if first == last:
            o = first << _BITS
            return self._leaf(first)[start - o : stop - o]
        return np.concatenate([self._leaf(b) for b in range(first, last + 1)])[start - (first << _BITS):
                                                                                 stop - (first << _BITS)]

    def take(self, idx: np.ndarray) -> np.ndarray:
        """Rows at the integer indices ``idx`` (any shape), gathered leaf by leaf."""
        if self._flat is not None:
            return self._flat[idx]
        idx = np.asarray(idx, dtype=np.intp)
        leaf_ids = idx >> _BITS
        u, inv = np.unique(leaf_ids, return_inverse=True)
        if 4 * u.size > ((self._n + _MASK) >> _BITS):
            return self.to_array()[idx]
        block = np.concatenate([self._leaf(int(b)) for b in u])
        return block[inv.reshape(idx.shape) * _FAN + (idx & _MASK)]

    def take_window(self, idx: np.ndarray, width: int) -> np.ndarray:
        """Rows ``idx[j] .. idx[j] + width - 1`` for every j: shape (len(idx), width, *row_shape)."""
        if self._flat is not None:
            return self._flat[np.asarray(idx, dtype=np.intp)[:, None] + np.arange(width)]
        return np.stack([self.take(idx + j) for j in range(width)], axis=1)

    def to_array(self) -> np.ndarray:
        """All rows as one read-only contiguous array (computed once, then cached)."""
        if self._flat is None:
            n_leaves = (self._n + _MASK) >> _BITS
            flat = np.concatenate([self._leaf(b) for b in range(n_leaves)])[: self._n]
            flat.setflags(write=False)
            self._flat = flat
        return self._flat

    def set_range(self, start: int, values: np.ndarray) -> PVec:
        """A new PVec equal to this one except rows ``start..start+len(values)-1`` which become ``values``."""
        stop = start + values.shape[0]
        root = self._root_list()
        new_root = root.copy()
        levels = self._levels
        # per level: (prefix, copied node) of the last internal node copied, so consecutive leaves that
        # share a parent copy it once
        last_copy: list[Any] = [None] * levels
        for b in range(start >> _BITS, ((stop - 1) >> _BITS) + 1):
            node = new_root
            for level in range(levels - 1, 0, -1):
                slot = (b >> (_BITS * level)) & _MASK
                prefix = b >> (_BITS * level)
                lc = last_copy[level]
                if lc is not None and lc[0] == prefix:
                    child = lc[1]
                else:
                    old = node[slot]
                    child = [None] * _FAN if old is None else old.copy()
                    node[slot] = child
                    last_copy[level] = (prefix, child)
                node = child
            slot = b & _MASK
            old = node[slot]
            leaf = np.zeros((_FAN,) + self._row_shape, dtype=self._dtype) if old is None else old.copy()
            lo = max(start, b << _BITS)
            hi = min(stop, (b + 1) << _BITS)
            leaf[lo - (b << _BITS) : hi - (b << _BITS)] = values[lo - start : hi - start]
            leaf.setflags(write=False)
            node[slot] = leaf
        return PVec._from_root(self._n, levels, new_root, self._row_shape, self._dtype)

    def set_rows(self, idx: Iterable[int], values: np.ndarray) -> PVec:
        """A new PVec equal to this one except rows ``idx`` (distinct) which become ``values``."""
        idx = [int(k) for k in idx]
        values = np.asarray(values, dtype=self._dtype)

        def put(leaf: np.ndarray, slot: int, j: int) -> None:
            leaf[slot] = values[j]

        root = self._assoc(idx, put)
        return PVec._from_root(self._n, self._levels, root, self._row_shape, self._dtype)


class PObj(_Trie):
    """An immutable sparse array of ``n`` Python objects (``None`` where unset) with cheap updates.

    ``count`` is the number of set entries; iteration over set entries visits only non-empty leaves.
    """

    __slots__ = ("count",)

    def __init__(self, n: int) -> None:
        super().__init__(n, _levels_for(n), [None] * _FAN)
        self.count = 0

    def _empty_leaf(self) -> list:
        return [None] * _FAN

    def _copy_leaf(self, leaf: list) -> list:
        return list(leaf)

    def get(self, k: int) -> Any:
        leaf = self._leaf(k >> _BITS)
        return None if leaf is None else leaf[k & _MASK]

    def set_items(self, idx: Sequence[int], values: Sequence[Any]) -> PObj:
        """A new PObj with entries ``idx`` (distinct) set to ``values`` (``None`` clears an entry)."""
        delta = [0]

        def put(leaf: list, slot: int, j: int) -> None:
            v = values[j]
            delta[0] += (v is not None) - (leaf[slot] is not None)
            leaf[slot] = v

        root = self._assoc([int(k) for k in idx], put)
        obj = PObj.__new__(PObj)
        _Trie.__init__(obj, self._n, self._levels, root)
        obj.count = self.count + delta[0]
        return obj

    def set_range(self, start: int, values: Sequence[Any]) -> PObj:
        """A new PObj with entries ``start .. start+len(values)-1`` set to ``values`` (the common case of
        :meth:`set_items`: consecutive entries within one leaf take a short path)."""
        stop = start + len(values)
        if (start >> _BITS) != ((stop - 1) >> _BITS):
            return self.set_items(range(start, stop), values)
        new_root = self._root_list().copy()
        parent, slot = self._path_to_leaf(new_root, start >> _BITS)
        old = parent[slot]
        leaf = [None] * _FAN if old is None else old.copy()
        lo = start & _MASK
        delta = 0
        for j, v in enumerate(values):
            delta += (v is not None) - (leaf[lo + j] is not None)
            leaf[lo + j] = v
        parent[slot] = leaf
        obj = PObj.__new__(PObj)
        _Trie.__init__(obj, self._n, self._levels, new_root)
        obj.count = self.count + delta
        return obj

    def items(self) -> list[tuple[int, Any]]:
        """All set entries as (index, object), ascending; visits only non-empty subtrees."""
        out: list[tuple[int, Any]] = []

        def walk(node: list | None, level: int, base: int) -> None:
            if node is None:
                return
            if level == 0:
                for s, v in enumerate(node):
                    if v is not None:
                        out.append((base + s, v))
                return
            width = 1 << (_BITS * level)
            for s, child in enumerate(node):
                walk(child, level - 1, (base + s * width))

        if self.count:
            width = _FAN
            for s, child in enumerate(self._root_list()):
                walk(child, self._levels - 1, s * (width << (_BITS * (self._levels - 1))))
        return out
