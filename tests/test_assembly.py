"""Global assembly: the refilled CSR Pattern, the skfem COOData path and a dense loop.

The reference is the textbook scatter ``K[dofs[e, a], dofs[e, b]] += k_e[a, b]`` written
as a plain Python loop over elements, and ``f[dofs[e, a]] += f_e[a]`` for vectors.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from bipanto import PAPER_PARAMS, SpringModel, bipantographic
from bipanto.assembly import (
    Pattern,
    ReducedPattern,
    add_term,
    assemble_coo,
    assemble_vector,
    to_coo,
)
from bipanto.elements import compiled
from tests._helpers import perturbed


def dense_matrix(dofs_list, blocks_list, n):
    K = np.zeros((n, n))
    for dofs, blocks in zip(dofs_list, blocks_list):
        for d, b in zip(dofs, blocks):
            for a in range(len(d)):
                for c in range(len(d)):
                    K[d[a], d[c]] += b[a, c]
    return K


def dense_vector(dofs_list, vecs_list, n):
    f = np.zeros(n)
    for dofs, vecs in zip(dofs_list, vecs_list):
        for d, v in zip(dofs, vecs):
            for a in range(len(d)):
                f[d[a]] += v[a]
    return f


def random_terms(n: int, seed: int):
    """Two terms (4- and 6-dof elements) with random dofs, repeated dofs and random data."""
    rng = np.random.default_rng(seed)
    dofs = [rng.integers(0, n, size=(30, 4)), rng.integers(0, n, size=(20, 6))]
    dofs[0][0] = [1, 1, 2, 2]  # a dof repeated inside one element
    blocks = [rng.standard_normal((30, 4, 4)), rng.standard_normal((20, 6, 6))]
    vecs = [rng.standard_normal((30, 4)), rng.standard_normal((20, 6))]
    return dofs, blocks, vecs


def test_pattern_coo_and_dense_agree():
    n = 25
    dofs, blocks, _ = random_terms(n, 0)
    ref = dense_matrix(dofs, blocks, n)
    pat = Pattern(dofs, n)
    A = pat.fill(blocks)
    B = assemble_coo(dofs, blocks, n)
    assert sp.issparse(A) and sp.issparse(B) and A.shape == B.shape == (n, n)
    np.testing.assert_allclose(A.toarray(), ref, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(B.toarray(), ref, rtol=1e-13, atol=1e-13)
    # the pattern is a valid canonical CSR structure covering exactly the touched entries
    assert A.has_sorted_indices
    touched = dense_matrix(dofs, [np.ones_like(b) for b in blocks], n) > 0
    assert pat.nnz == int(touched.sum())
    # refilling with other data reuses the structure
    blocks2 = [2.0 * b + 1.0 for b in blocks]
    np.testing.assert_allclose(
        pat.fill(blocks2).toarray(), dense_matrix(dofs, blocks2, n), rtol=1e-13, atol=1e-13
    )


def test_to_coo_single_term():
    """skfem COOData of one term converts to the same matrix as the dense scatter."""
    n = 12
    dofs, blocks, _ = random_terms(n, 1)
    M = to_coo(dofs[1], blocks[1], n).tocsr()
    np.testing.assert_allclose(M.toarray(), dense_matrix(dofs[1:], blocks[1:], n), atol=1e-13)


def test_assemble_vector_vs_loop():
    n = 25
    dofs, _, vecs = random_terms(n, 2)
    f = assemble_vector(dofs, vecs, n)
    np.testing.assert_allclose(f, dense_vector(dofs, vecs, n), rtol=1e-13, atol=1e-13)
    ref = np.zeros(n)
    for d, v in zip(dofs, vecs):
        np.add.at(ref, d.ravel(), v.ravel())
    np.testing.assert_allclose(f, ref, rtol=1e-13, atol=1e-13)


def test_empty_terms():
    n = 5
    empty = np.zeros((0, 4), dtype=np.int64)
    assert assemble_coo([empty], [np.zeros((0, 4, 4))], n).nnz == 0
    assert assemble_coo([], [], n).shape == (n, n)
    np.testing.assert_array_equal(assemble_vector([empty], [np.zeros((0, 4))], n), 0.0)


def test_pattern_rejects_wrong_block_shape():
    dofs, blocks, _ = random_terms(10, 3)
    pat = Pattern(dofs, 10)
    with pytest.raises(ValueError, match="does not fit pattern"):
        pat.fill([blocks[0][:5], blocks[1]])


def test_model_tangent_both_paths():
    """On a real sheet: the model's Pattern tangent equals the COOData path and a dense loop."""
    net = bipantographic(2, 2)
    model = SpringModel(net, PAPER_PARAMS)
    q = perturbed(net.q0, 0.3, seed=4)
    vals = [t.evaluate(q) for t in model.terms]
    dofs = [v.dofs for v in vals]
    blocks = [v.tangent for v in vals]
    ref = dense_matrix(dofs, blocks, net.n_dof)
    _, f, K = model.evaluate(q)
    np.testing.assert_allclose(K.toarray(), ref, rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(
        assemble_coo(dofs, blocks, net.n_dof).toarray(), ref, rtol=1e-12, atol=1e-10
    )
    np.testing.assert_allclose(
        f, dense_vector(dofs, [v.force for v in vals], net.n_dof), rtol=1e-12, atol=1e-12
    )


@pytest.mark.skipif(not compiled.AVAILABLE, reason="numba not installed")
def test_add_term_is_bincount_bit_for_bit():
    """The compiled one-pass scatter makes the additions of ``bincount`` in its order: the
    same rounding (compared as bytes), and an empty term leaves ``out`` alone."""
    n = 25
    dofs, _, vecs = random_terms(n, 5)
    vecs = [v * 10.0 ** np.arange(-6, 6, 12 / v.shape[1])[None, :] for v in vecs]  # rounding
    out = np.zeros(n)
    for d, v in zip(dofs, vecs):
        add_term(out, d, v)
    assert out.tobytes() == assemble_vector(dofs, vecs, n).tobytes()
    signed = np.full(n, -0.0)
    add_term(signed, np.zeros((0, 4), dtype=np.int64), np.zeros((0, 4)))
    assert np.all(np.signbit(signed))


def test_reduced_pattern_unit_weights_same_bits():
    """Entries between dofs of weight 1 skip the weight product; the refill is the same
    matrix byte for byte as with every weight gathered, and both match the dense
    ``Σ w_i K_ij w_j`` of the definition."""
    n, nz = 25, 19
    dofs, blocks, _ = random_terms(n, 6)
    rng = np.random.default_rng(7)
    index = np.full(n, -1)
    index[rng.permutation(n)[:22]] = rng.permutation(np.r_[np.arange(nz), [15, 16, 17]])
    unit = (index >= 0) & (index < 12)  # "free" dofs: weight exactly 1
    w = np.where(unit, 1.0, rng.uniform(-2.0, 2.0, n))
    plain = ReducedPattern(dofs, index, nz).fill(blocks, w)
    masked = ReducedPattern(dofs, index, nz, unit=unit).fill(blocks, w)
    assert masked.data.tobytes() == plain.data.tobytes()
    np.testing.assert_array_equal(masked.indices, plain.indices)
    K = dense_matrix(dofs, blocks, n)
    ref = np.zeros((nz, nz))
    kept = np.flatnonzero(index >= 0)
    for i in kept:
        for j in kept:
            ref[index[i], index[j]] += w[i] * K[i, j] * w[j]
    np.testing.assert_allclose(masked.toarray(), ref, rtol=1e-12, atol=1e-12)


def test_reduced_pattern_refills_are_independent_matrices():
    """Refills are copies of one checked scipy matrix with their own values: equal to the
    matrix scipy's constructor builds from the same arrays, sorted, carrying the
    pattern's token, and a change to one refill's values leaves the others alone."""
    n = 25
    dofs, blocks, _ = random_terms(n, 8)
    pat = ReducedPattern(dofs, np.arange(n), n, weighted=False)
    a = pat.fill(blocks)
    b = pat.fill([2.0 * x for x in blocks])
    ref = sp.csr_matrix((a.data.copy(), pat.indices, pat.indptr), shape=(n, n))
    assert isinstance(a, sp.csr_matrix) and a.shape == (n, n) and a.has_sorted_indices
    assert a.pattern_token is pat.token and b.pattern_token is pat.token
    np.testing.assert_array_equal(a.toarray(), ref.toarray())
    np.testing.assert_allclose(a.toarray(), dense_matrix(dofs, blocks, n), rtol=1e-13, atol=1e-13)
    np.testing.assert_array_equal(b.toarray(), 2.0 * a.toarray())  # doubling is exact
    x = np.arange(n, dtype=float)
    np.testing.assert_array_equal(a @ x, ref @ x)
    a.data[:] = 0.0
    np.testing.assert_array_equal(b.toarray(), 2.0 * ref.toarray())


@pytest.mark.parametrize("chunk", [1, 3, 7, 100])
@pytest.mark.parametrize("weighted", [False, True])
def test_reduced_pattern_chunked_fill_is_the_whole_fill(chunk, weighted):
    """Blocks given ``chunk`` elements at a time (masked entries of dropped dofs, weights,
    a repeated dof) refill the same matrix as all blocks at once, byte for byte: the same
    additions in the same order."""
    n, nz = 25, 19
    dofs, blocks, _ = random_terms(n, 11)
    rng = np.random.default_rng(12)
    index = np.full(n, -1)
    index[rng.permutation(n)[:22]] = rng.permutation(np.r_[np.arange(nz), [15, 16, 17]])
    w = rng.uniform(-2.0, 2.0, n) if weighted else None
    pat = ReducedPattern(dofs, index, nz, weighted=weighted)
    whole = pat.fill(blocks, w)
    chunks = (
        (k, e0, min(e0 + chunk, len(b)), b[e0 : e0 + chunk])
        for k, b in enumerate(blocks)
        for e0 in range(0, len(b), chunk)
    )
    parts = pat.fill_chunks(chunks, w)
    assert parts.data.tobytes() == whole.data.tobytes()


def test_model_tangent_chunks_are_its_element_tangents():
    """``SpringModel.tangent_chunks`` yields, chunk by chunk, the element tangents that
    ``element_values`` gives for the whole term (the kernels are per element), and
    ``term_tangent`` those of any subset."""
    net = bipantographic(4, 3)
    model = SpringModel(net, PAPER_PARAMS)
    q = perturbed(net.q0, 0.05, seed=3)
    vals, _ = model.element_values(q, 2)
    got: dict[int, list] = {}
    for k, e0, e1, K in model.tangent_chunks(q, 7):
        assert K.shape == (e1 - e0, *vals[k].tangent.shape[1:])
        got.setdefault(k, []).append(K)
    assert sorted(got) == list(range(len(vals)))
    for k, v in enumerate(vals):
        assert np.concatenate(got[k]).tobytes() == v.tangent.tobytes()
        sel = np.arange(0, len(v.tangent), 5)
        assert model.term_tangent(k, q, sel).tobytes() == v.tangent[sel].tobytes()
