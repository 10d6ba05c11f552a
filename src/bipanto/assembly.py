"""Global assembly of element blocks into sparse arrays.

This is the only module that touches scikit-fem's assembly internals and the
only place where the element-array layout meets skfem's. Element arrays in
bipanto are ``(m, nd)`` vectors and ``(m, nd, nd)`` matrices (element axis
first); skfem's :class:`COOData` stores ``data[i, j, e]`` flattened with the
element axis last, so the conversion happens here.

Two paths:

* :func:`assemble_coo` builds skfem ``COOData`` blocks (one per term) and
  sums them to CSR with skfem's machinery — general, used for one-off
  assembly and for terms whose connectivity changes (contact);
* :class:`Pattern` builds the CSR sparsity pattern of a fixed connectivity
  once and refills its data with :func:`numpy.bincount` on every Newton
  iteration, which is ~10x faster (``benchmarks/bench_assembly.py``).
"""

from __future__ import annotations

import copy
import threading
from collections import OrderedDict
from collections.abc import Iterable, Sequence

import numpy as np
import scipy.sparse as sp
from skfem.assembly.form.coo_data import COOData

from .elements import compiled

_NONE_I = np.zeros(0, np.int64)
_NONE_F = np.zeros(0)
_NONE_B = np.zeros(0, bool)


def to_coo(dofs: np.ndarray, blocks: np.ndarray, n_dof: int) -> COOData:
    """Element matrices ``(m, nd, nd)`` on ``dofs`` ``(m, nd)`` as skfem ``COOData``."""
    m, nd = dofs.shape
    rows = np.broadcast_to(dofs[:, :, None], (m, nd, nd))
    cols = np.broadcast_to(dofs[:, None, :], (m, nd, nd))
    # skfem layout: local index first, element last
    indices = np.stack([np.moveaxis(rows, 0, -1).ravel(), np.moveaxis(cols, 0, -1).ravel()])
    data = np.moveaxis(blocks, 0, -1).ravel()
    return COOData(indices, data, (n_dof, n_dof), (nd, nd))


def assemble_coo(
    dofs: Sequence[np.ndarray], blocks: Sequence[np.ndarray], n_dof: int
) -> sp.csr_matrix:
    """Sum element matrices of several terms into a CSR matrix via skfem ``COOData``."""
    total = sum((to_coo(d, b, n_dof) for d, b in zip(dofs, blocks) if len(d)), start=0)
    if isinstance(total, int):
        return sp.csr_matrix((n_dof, n_dof))
    return total.tocsr()


def assemble_vector(
    dofs: Sequence[np.ndarray], vectors: Sequence[np.ndarray], n_dof: int
) -> np.ndarray:
    """Sum element vectors ``(m, nd)`` on ``dofs`` ``(m, nd)`` into ``(n_dof,)``."""
    out = np.zeros(n_dof)
    for d, v in zip(dofs, vectors):
        if len(d):
            out += np.bincount(d.ravel(), weights=v.ravel(), minlength=n_dof)
    return out


@compiled.njit(cache=True)
def add_term(out: np.ndarray, dofs: np.ndarray, vectors: np.ndarray) -> None:
    """``out += bincount(dofs, vectors)`` for one term, bit for bit, in one pass.

    The term's sum is accumulated apart, element by element in row-major order, and
    then added to ``out``, as :func:`assemble_vector` does term by term: the same
    additions in the same order, so the same rounding. ``dofs`` ``(m, nd)`` must be
    valid indices of ``out`` (not checked: for spring terms built from a network).
    """
    m, nd = dofs.shape
    if m == 0:
        return  # assemble_vector skips empty terms (0.0 + -0.0 would change a sign)
    acc = np.zeros(out.size)
    for e in range(m):
        for i in range(nd):
            acc[dofs[e, i]] += vectors[e, i]
    for j in range(out.size):
        out[j] += acc[j]


class Pattern:
    """CSR sparsity pattern of a fixed set of element connectivities, refilled in place.

    Parameters
    ----------
    dofs
        One ``(m_t, nd_t)`` dof array per term, in the order the blocks will be
        passed to :meth:`fill`.
    n_dof
        Matrix size.
    """

    def __init__(self, dofs: Sequence[np.ndarray], n_dof: int) -> None:
        self.n_dof = int(n_dof)
        self.shapes = [tuple(d.shape) for d in dofs]
        rows, cols = [], []
        for d in dofs:
            m, nd = d.shape
            rows.append(np.broadcast_to(d[:, :, None], (m, nd, nd)).ravel())
            cols.append(np.broadcast_to(d[:, None, :], (m, nd, nd)).ravel())
        r = np.concatenate(rows) if rows else np.zeros(0, np.int64)
        c = np.concatenate(cols) if cols else np.zeros(0, np.int64)
        # row-major keys sort exactly into CSR order
        keys, self._slot = np.unique(r * self.n_dof + c, return_inverse=True)
        self.indices = (keys % self.n_dof).astype(np.int32)
        self.indptr = np.searchsorted(keys // self.n_dof, np.arange(self.n_dof + 1)).astype(
            np.int32
        )
        self.nnz = len(keys)

    def fill(self, blocks: Sequence[np.ndarray]) -> sp.csr_matrix:
        """CSR matrix with the summed element matrices ``(m_t, nd_t, nd_t)``."""
        for b, s in zip(blocks, self.shapes):
            if b.shape != (s[0], s[1], s[1]):
                raise ValueError(f"block of shape {b.shape} does not fit pattern term {s}")
        vals = np.concatenate([b.ravel() for b in blocks]) if blocks else np.zeros(0)
        data = np.bincount(self._slot, weights=vals, minlength=self.nnz)
        return sp.csr_matrix((data, self.indices, self.indptr), shape=(self.n_dof, self.n_dof))


def _unique_inverse(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sorted unique values of ``keys`` and the index of each entry among them.

    Same result as ``np.unique(keys, return_inverse=True)`` with fewer
    temporaries alive at once (at most three arrays the size of ``keys``).
    """
    n = keys.size
    if n == 0:
        return keys.copy(), np.zeros(0, np.int64)
    order = np.argsort(keys)
    sk = keys[order]
    del keys
    flag = np.empty(n, dtype=bool)
    flag[0] = True
    np.not_equal(sk[1:], sk[:-1], out=flag[1:])
    ukeys = sk[flag]
    del sk
    inv = np.cumsum(flag, dtype=np.int64)
    inv -= 1
    del flag
    slots = np.empty(n, dtype=np.int64)
    slots[order] = inv
    return ukeys, slots


class ReducedPattern:
    """Sparsity pattern of ``J^T K J`` for an elimination map with diagonal-like ``J``.

    Each global dof ``i`` maps to at most one reduced coordinate ``index[i]``
    (``-1``: eliminated) with a weight ``w[i] = ∂q_i/∂z_index[i]``. Then
    ``(J^T K J)_{ab} = Σ_{i→a, j→b} w_i K_ij w_j`` is refilled directly from the
    element blocks, without forming ``K`` or sparse products.

    Parameters
    ----------
    dofs
        One ``(m_t, nd_t)`` dof array per term.
    index
        Reduced coordinate of every global dof, ``(n_dof,)``, ``-1`` if none.
    nz
        Number of reduced coordinates.
    weighted
        Whether :meth:`fill` takes weights.
    unit
        Optional ``(n_dof,)`` mask of the dofs whose weight is always exactly 1 (free
        dofs): entries between two of them skip the weight gathers (A3's refill, a rigid
        body on 2 % of the dofs: about half the time); the product ``v · 1 · 1`` they
        skip is ``v`` exactly, so the matrix is the same bit for bit.
    """

    def __init__(
        self,
        dofs: Sequence[np.ndarray],
        index: np.ndarray,
        nz: int,
        weighted: bool = True,
        unit: np.ndarray | None = None,
    ) -> None:
        self.nz = int(nz)
        self.shapes = [tuple(d.shape) for d in dofs]
        # memory matters on large sheets (73M block entries at 300×300 cells): keys are
        # built per term, kept entries are marked with a boolean mask, and the unique /
        # inverse step frees its temporaries as it goes
        keys, masks = [], []
        for d in dofs:
            ri = index[d]
            k = (ri[:, :, None] * self.nz + ri[:, None, :]).ravel()
            m = (
                np.broadcast_to(ri[:, :, None] >= 0, (*ri.shape, ri.shape[1]))
                & np.broadcast_to(ri[:, None, :] >= 0, (*ri.shape, ri.shape[1]))
            ).ravel()
            masks.append(None if m.all() else m)
            keys.append(k if m.all() else k[m])
        sizes = [len(k) for k in keys]
        ukeys, slots = _unique_inverse(np.concatenate(keys) if keys else np.zeros(0, np.int64))
        del keys
        self._terms = []
        starts = np.cumsum([0, *sizes])
        for i, (d, m) in enumerate(zip(dofs, masks)):
            slot = slots[starts[i] : starts[i + 1]]
            if len(ukeys) < 2**31:  # half the memory (73M entries at 300×300 cells)
                slot = slot.astype(np.int32)
            rc = needw = None
            if weighted:
                nd = d.shape[1]
                r = np.broadcast_to(d[:, :, None], (d.shape[0], nd, nd)).ravel()
                c = np.broadcast_to(d[:, None, :], (d.shape[0], nd, nd)).ravel()
                rc = (r, c) if m is None else (r[m], c[m])
                rc = tuple(x.astype(np.int32 if index.size < 2**31 else np.int64) for x in rc)
                if unit is not None:
                    needw = ~(unit[rc[0]] & unit[rc[1]])
            self._terms.append((m, slot, rc, needw))
        self.indices = (ukeys % self.nz).astype(np.int32)
        self.indptr = np.searchsorted(ukeys // self.nz, np.arange(self.nz + 1)).astype(np.int32)
        self.nnz = len(ukeys)
        self._diag: dict[tuple[int, int], np.ndarray] = {}
        self._kept: dict[int, np.ndarray] = {}
        #: identifies the matrices :meth:`fill` returns as having this pattern
        self.token = object()
        self._template: sp.csr_matrix | None = None

    def diagonal_slots(self, start: int, count: int) -> np.ndarray:
        """Positions in :meth:`fill`'s ``data`` of the diagonal entries ``start … start +
        count - 1`` (cached); a missing one is an error."""
        key = (start, count)
        if key not in self._diag:
            a = np.arange(start, start + count)
            pos = np.empty(count, np.int64)
            for i, r in enumerate(a):
                row = self.indices[self.indptr[r] : self.indptr[r + 1]]
                k = np.searchsorted(row, r)
                if k >= row.size or row[k] != r:
                    raise ValueError(f"reduced coordinate {r} has no diagonal entry in the pattern")
                pos[i] = self.indptr[r] + k
            self._diag[key] = pos
        return self._diag[key]

    def fill(self, blocks: Sequence[np.ndarray], w: np.ndarray | None = None) -> sp.csr_matrix:
        """Reduced CSR matrix from element blocks and dof weights ``w`` (``None``: all 1)."""
        return self.fill_chunks(((k, 0, len(b), b) for k, b in enumerate(blocks)), w)

    def fill_chunks(
        self, chunks: Iterable[tuple[int, int, int, np.ndarray]], w: np.ndarray | None = None
    ) -> sp.csr_matrix:
        """:meth:`fill` from blocks that come in chunks ``(term, e0, e1, blocks)``: the
        ``(e1 - e0, n, n)`` blocks of elements ``e0 … e1 - 1`` of term ``term``.

        A generator's chunk is scattered and dropped before the next is made, so a large
        sheet's tangent is assembled without holding every element block (300×300 cells:
        about 1 GB of them). Chunks in term and element order add in :meth:`fill`'s order.
        """
        data = np.zeros(self.nnz)
        for k, e0, e1, b in chunks:
            self._scatter(data, k, e0, e1, b, w)
        return self._matrix(data)

    def _scatter(self, data, k: int, e0: int, e1: int, b: np.ndarray, w) -> None:
        """Add the blocks ``b`` of elements ``e0 … e1 - 1`` of term ``k`` into ``data``."""
        m, slot, rc, needw = self._terms[k]
        if w is not None and rc is None:
            raise ValueError("this pattern was built without weights (weighted=False)")
        n2 = self.shapes[k][1] ** 2
        if e0 == 0 and e1 == self.shapes[k][0]:
            j0, j1 = 0, len(slot)  # the whole term
        elif m is None:
            j0, j1 = e0 * n2, e1 * n2
        else:
            kept = self._kept_before(k)
            j0, j1 = int(kept[e0]), int(kept[e1])
        mask = None if m is None else m[e0 * n2 : e1 * n2]
        slot = slot[j0:j1]
        if compiled.AVAILABLE:
            # one fused pass (numba) instead of mask copy + weight gathers + bincount
            vals = np.ascontiguousarray(b).reshape(-1)
            mask = _NONE_B if mask is None else mask
            if w is None:
                compiled.scatter_block(data, slot, vals, mask, _NONE_F, _NONE_I, _NONE_I, _NONE_B)
            else:
                some = _NONE_B if needw is None else needw[j0:j1]
                compiled.scatter_block(data, slot, vals, mask, w, rc[0][j0:j1], rc[1][j0:j1], some)
            return
        vals = b.ravel() if mask is None else b.ravel()[mask]
        if w is not None:
            vals = vals * (w[rc[0][j0:j1]] * w[rc[1][j0:j1]])
        data += np.bincount(slot, weights=vals, minlength=self.nnz)

    def _kept_before(self, k: int) -> np.ndarray:
        """Kept block entries of term ``k`` before each element ``(n_elements + 1,)`` (cached)."""
        if k not in self._kept:
            m = self._terms[k][0]
            n2 = self.shapes[k][1] ** 2
            self._kept[k] = np.r_[0, np.cumsum(m.reshape(-1, n2).sum(axis=1))]
        return self._kept[k]

    def _matrix(self, data: np.ndarray) -> sp.csr_matrix:
        """A CSR matrix of this pattern holding ``data``.

        A shallow copy of one matrix built and checked by scipy, with ``data`` swapped
        in: scipy's constructor re-checks the index arrays every time (55 µs of a
        110-µs A1 refill, 8 ms of a cost evaluation). Every refill shares the pattern's
        index arrays, as scipy's constructor did (it does not copy them).
        """
        if self._template is None:
            T = sp.csr_matrix((np.zeros(self.nnz), self.indices, self.indptr), shape=(self.nz,) * 2)
            # sorted by construction: spares every consumer scipy's O(nnz) check
            T.has_sorted_indices = True
            # the same pattern as every other refill: lets a factorisation skip comparing
            # index arrays (solver.linear)
            T.pattern_token = self.token
            self._template = T
        M = copy.copy(self._template)
        M.data = data
        return M


#: patterns with at most this many block entries are kept by :func:`reduced_pattern`
CACHE_ENTRIES = 2_000_000
#: patterns kept (least recently used dropped first)
CACHE_SIZE = 16
_CACHE: OrderedDict[tuple, ReducedPattern] = OrderedDict()
_CACHE_LOCK = threading.Lock()


def reduced_pattern(
    dofs: Sequence[np.ndarray],
    index: np.ndarray,
    nz: int,
    weighted: bool = True,
    unit: np.ndarray | None = None,
) -> ReducedPattern:
    """:class:`ReducedPattern` of these arguments, shared between solvers of one problem.

    Building the pattern of the A1 tangent takes ~3 ms, a twentieth of a whole path,
    and a fit rebuilds it for every simulation of every experiment: patterns of up
    to :data:`CACHE_ENTRIES` block entries are kept, keyed by the arrays' contents
    (a pattern is never modified after construction). Larger ones are built afresh
    (one at 300×300 cells takes GBs).
    """
    entries = sum(d.shape[0] * d.shape[1] ** 2 for d in dofs)
    if entries > CACHE_ENTRIES:
        return ReducedPattern(dofs, index, nz, weighted)  # no unit mask: 1 byte an entry
    key = (
        int(nz),
        bool(weighted),
        np.ascontiguousarray(index, np.int64).tobytes(),
        tuple((d.shape, np.ascontiguousarray(d, np.int64).tobytes()) for d in dofs),
        None if unit is None else np.ascontiguousarray(unit, bool).tobytes(),
    )
    with _CACHE_LOCK:
        hit = _CACHE.get(key)
        if hit is not None:
            _CACHE.move_to_end(key)
            return hit
    pattern = ReducedPattern(dofs, index, nz, weighted, unit)
    with _CACHE_LOCK:
        _CACHE[key] = pattern
        while len(_CACHE) > CACHE_SIZE:
            _CACHE.popitem(last=False)
    return pattern
