"""The sparse LU's vector layout gives the scalar algorithm's numbers to the bit.

The compiled block LU stores its 3 x 3 blocks in rows of four lanes (complex ones as a real and an
imaginary plane) and runs its row operations as LLVM vector arithmetic (``kernels.LANES``). The
reference here is the scalar algorithm written out in plain Python floats and complexes, entry by
entry in the order the scalar kernels used: CPython's float arithmetic is the same IEEE double
arithmetic, and its complex product and quotient are the formulas Numba compiles (a real operand
promoted to complex with imaginary part 0.0, as Numba promotes it). So every factor entry, pivot,
solution and fallback decision must match bit for bit (signed zeros included), on Jacobians of
real states: lumped and with rods as beams (N = 16), both vehicles, step sizes from 1e-7 to 3e-2
s, a node block with a zero pivot and one with a growth past ``GROWTH_MAX`` (both handed to the
dense LAPACK LU).
"""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from tensegrity_mj.analytic import kernels
from tensegrity_mj.frames import parse_attitude
from tensegrity_mj.network import build_network
from tensegrity_mj.scenario import wall_scenario
from tensegrity_mj.spec import load_spec

STEPS = (1e-7, 1e-5, 1e-3, 3e-2)


def _mag(x):
    return abs(x.real) + abs(x.imag)


def _c(x, cplx):
    """A real operand as the kernel's arithmetic sees it: promoted to complex (imaginary 0.0)
    beside a complex one."""
    return complex(float(x), 0.0) if cplx else float(x)


def reference_factor(shift, st, kb, cb):
    """The scalar block LU (minimum-degree order, pivoting inside each node block, growth check)
    in Python arithmetic: (0 or 1, blocks, pivots, inverse pivots) as nested lists."""
    perm, rptr, tptr, tgt = (st[i].tolist() for i in (0, 1, 3, 4))
    n = len(perm)
    n_off = rptr[n]
    cplx = isinstance(shift, complex)
    kb, cb = kb[:, :, :3].tolist(), cb[:, :, :3].tolist()
    inv = _c(1.0, cplx) / shift
    blocks, amax = [], 0.0
    for b in range(n + 2 * n_off):
        rows = []
        for r in range(3):
            row = []
            for c in range(3):
                val = _c(-cb[b][r][c], cplx) - _c(kb[b][r][c], cplx) * inv
                if b < n and r == c:
                    val = val + shift
                row.append(val)
                amax = max(amax, _mag(val))
            rows.append(row)
        blocks.append(rows)
    piv = [[0, 0, 0] for _ in range(n)]
    invd = [[0.0, 0.0, 0.0] for _ in range(n)]
    gmax = 0.0
    for k in range(n):
        d = blocks[k]
        for c in range(3):
            p, big = c, _mag(d[c][c])
            for r in range(c + 1, 3):
                if _mag(d[r][c]) > big:
                    big, p = _mag(d[r][c]), r
            piv[k][c] = p
            if big == 0:
                return 1, blocks, piv, invd
            d[c], d[p] = d[p], d[c]
            rinv = _c(1.0, cplx) / d[c][c]
            invd[k][c] = rinv
            for r in range(c + 1, 3):
                lr = d[r][c] * rinv
                d[r][c] = lr
                for q in range(c + 1, 3):
                    d[r][q] = d[r][q] - lr * d[c][q]
        gmax = max([gmax] + [_mag(x) for row in d for x in row])
        for e in range(rptr[k], rptr[k + 1]):
            u, lo = blocks[n + e], blocks[n + n_off + e]
            for c in range(2):
                u[c], u[piv[k][c]] = u[piv[k][c]], u[c]
            for q in range(3):
                a0 = u[0][q]
                a1 = u[1][q] - d[1][0] * a0
                a2 = u[2][q] - (d[2][0] * a0 + d[2][1] * a1)
                u[1][q], u[2][q] = a1, a2
            for r in range(3):
                y0 = lo[r][0] * invd[k][0]
                y1 = (lo[r][1] - y0 * d[0][1]) * invd[k][1]
                y2 = (lo[r][2] - y0 * d[0][2] - y1 * d[1][2]) * invd[k][2]
                lo[r] = [y0, y1, y2]
            gmax = max([gmax] + [_mag(x) for blk in (u, lo) for row in blk for x in row])
        t = tptr[k]
        for ea in range(rptr[k], rptr[k + 1]):
            lo = blocks[n + n_off + ea]
            for eb in range(rptr[k], rptr[k + 1]):
                u, tb = blocks[n + eb], blocks[tgt[t]]
                t += 1
                for r in range(3):
                    for q in range(3):
                        tb[r][q] = tb[r][q] - (
                            lo[r][0] * u[0][q] + lo[r][1] * u[1][q] + lo[r][2] * u[2][q]
                        )
    return (0 if gmax <= kernels.GROWTH_MAX * amax else 1), blocks, piv, invd


def reference_substitute(st, blocks, piv, invd, w):
    """Forward and backward substitution with :func:`reference_factor`'s factors, in place on
    the list w (elimination order, 3 per node)."""
    rptr, rcol = st[1].tolist(), st[2].tolist()
    n = len(rptr) - 1
    n_off = rptr[n]
    for k in range(n):
        k3 = 3 * k
        for c in range(3):
            p = piv[k][c]
            w[k3 + c], w[k3 + p] = w[k3 + p], w[k3 + c]
        d = blocks[k]
        w[k3 + 1] = w[k3 + 1] - d[1][0] * w[k3]
        w[k3 + 2] = w[k3 + 2] - (d[2][0] * w[k3] + d[2][1] * w[k3 + 1])
        w0, w1, w2 = w[k3 : k3 + 3]
        for e in range(rptr[k], rptr[k + 1]):
            lo, i3 = blocks[n + n_off + e], 3 * rcol[e]
            for r in range(3):
                w[i3 + r] = w[i3 + r] - (lo[r][0] * w0 + lo[r][1] * w1 + lo[r][2] * w2)
    for k in range(n - 1, -1, -1):
        k3 = 3 * k
        a = w[k3 : k3 + 3]
        for e in range(rptr[k], rptr[k + 1]):
            u, j3 = blocks[n + e], 3 * rcol[e]
            x = w[j3 : j3 + 3]
            for r in range(3):
                a[r] = a[r] - (u[r][0] * x[0] + u[r][1] * x[1] + u[r][2] * x[2])
        d = blocks[k]
        x2 = a[2] * invd[k][2]
        x1 = (a[1] - d[1][2] * x2) * invd[k][1]
        x0 = (a[0] - d[0][1] * x1 - d[0][2] * x2) * invd[k][0]
        w[k3 : k3 + 3] = [x0, x1, x2]


def _k_times(st, kb, vecs, zero):
    """K r on K's pattern row by row, for each vector of ``vecs`` (lists), starting from zero."""
    perm, bcol, krptr, krblk = (st[i].tolist() for i in (0, 6, 10, 11))
    kb = kb[:, :, :3].tolist()
    out = [[] for _ in vecs]
    for k in range(len(perm)):
        for v, o in zip(vecs, out):
            acc = [zero, zero, zero]
            for idx in range(krptr[k], krptr[k + 1]):
                b = krblk[idx]
                c3 = 3 * bcol[b]
                for r in range(3):
                    acc[r] = acc[r] + (
                        kb[b][r][0] * v[c3] + kb[b][r][1] * v[c3 + 1] + kb[b][r][2] * v[c3 + 2]
                    )
            o.extend(acc)
    return out


def reference_solve(st, ref, kb, shift, rhs, kr=None):
    """(shift I - J) out = rhs with the reference factors: K r (``kr``: given, else from the
    complex or real vector as the single solve forms it), the substitution, p = (r + q) / shift."""
    perm = st[0].tolist()
    cplx = isinstance(shift, complex)
    rhs = [complex(x) if cplx else float(x) for x in rhs.tolist()]
    half = len(rhs) // 2
    inv = _c(1.0, cplx) / shift
    if kr is None:
        kr = _k_times(st, kb, [rhs], rhs[0] * _c(0.0, cplx))[0]
    w = []
    for k in range(len(perm)):
        for c in range(3):
            w.append(rhs[half + 3 * perm[k] + c] + kr[3 * k + c] * inv)
    reference_substitute(st, ref[1], ref[2], ref[3], w)
    out = [None] * (2 * half)
    for k in range(len(perm)):
        for c in range(3):
            out[half + 3 * perm[k] + c] = w[3 * k + c]
    for a in range(half):
        out[a] = (rhs[a] + out[half + a]) * inv
    return np.array(out, complex if cplx else float)


def _bits_equal(a, b):
    a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
    return a.shape == b.shape and np.array_equal(a.view(np.int64), b.view(np.int64))


def _planes(fac, cplx):
    """The kernel's factor blocks as (real part, imaginary part) 3 x 3 arrays."""
    if cplx:
        return fac[0][:, :, 0, :3], fac[0][:, :, 1, :3]
    return fac[0][:, :, :3], np.zeros_like(fac[0][:, :, :3])


@njit
def _pair(kk, st, fac_r, fac_c, m_real, m_cplx, f_real, f_cplx, dw_real, dw_cplx):
    kernels._block_solve_pair(
        kk, st, fac_r, fac_c, m_real, m_cplx, f_real, f_cplx, dw_real, dw_cplx
    )


def _matrices(segments, vehicle):
    """(structure, K, C) of a perturbed mid-collision state of the reference wall case."""
    spec = load_spec("reference_wall")
    spec = spec.with_rod_segments(segments) if segments else spec
    net = build_network(spec, vehicle)
    scen = wall_scenario(spec, 5.0, parse_attitude("yaw=-90,roll=45"))
    x0, v0 = scen.initial_state(net)
    rng = np.random.default_rng(3)
    y = np.r_[
        x0.ravel() + 1e-3 * rng.standard_normal(x0.size), v0.ravel() + rng.standard_normal(v0.size)
    ]
    st = kernels.elimination_structure(net)
    params = kernels.kernel_params(net, scen.obstacles(), scen.gravity)
    half = y.size // 2
    kk, cc = np.zeros((half, half)), np.zeros((half, half))
    kernels.jacobian_pattern(params, y, 1e-4, kk, cc, st[7], st[8])
    return st, kk, cc


def _check(st, kk, cc, h, rng, expect=(None, None)):
    """Factorise and solve at step h with the kernels and with the reference; assert bit
    equality (or, where the reference declines, the dense LAPACK path's numbers)."""
    shifts = kernels._MU_REAL / h, kernels._MU_COMPLEX / h
    facs = kernels.factor_storage(st)
    kernels._gather_blocks(kk, cc, st, facs[0])
    infos = (
        kernels._block_factor_real(kk, cc, shifts[0], st, facs[0]),
        kernels._block_factor_complex(kk, cc, shifts[1], st, facs[1]),
    )
    half = kk.shape[0]
    b_r = rng.standard_normal(2 * half)
    b_c = b_r + 1j * rng.standard_normal(2 * half)
    pair = np.empty(2 * half), np.empty(2 * half, complex)
    _pair(kk, st, *facs, *shifts, b_r, b_c, *pair)
    refs = []
    for fac, shift, b, info, out, want in zip(facs, shifts, (b_r, b_c), infos, pair, expect):
        cplx = isinstance(shift, complex)
        ref = reference_factor(shift, st, fac[7], fac[8])
        refs.append(ref)
        assert fac[6][0] == ref[0]  # the same fallback decision
        if want is not None:
            assert ref[0] == want
        alone = np.empty_like(out)
        kernels._block_solve(kk, st, fac, shift, b, alone)
        if ref[0]:  # the dense LAPACK LU, as the kernel's dense path computes it
            lu, piv = np.empty_like(fac[4]), np.empty_like(fac[5])
            assert info == (kernels._factor_complex if cplx else kernels._factor_real)(
                kk, cc, shift, lu, piv
            )
            dense = np.empty_like(out)
            kernels._solve(kk, lu, piv, shift, b, dense)
            assert _bits_equal(alone, dense)
            continue
        blocks = np.array(ref[1], complex if cplx else float)
        re, im = _planes(fac, cplx)
        assert _bits_equal(re, blocks.real) and _bits_equal(im, blocks.imag)
        assert fac[1].tolist() == ref[2]
        assert _bits_equal(fac[2], np.array(ref[3], fac[2].dtype))
        assert _bits_equal(alone, reference_solve(st, ref, fac[7], shift, b))
    if not refs[0][0] and not refs[1][0]:  # the paired solve: K r of both in real arithmetic
        f_r = b_r.tolist()
        u, v = b_c.real.tolist(), b_c.imag.tolist()
        kr_r, kr_u, kr_v = _k_times(st, facs[0][7], [f_r, u, v], 0.0)
        kr_c = [complex(a, b) for a, b in zip(kr_u, kr_v)]
        assert _bits_equal(pair[0], reference_solve(st, refs[0], facs[0][7], shifts[0], b_r, kr_r))
        assert _bits_equal(pair[1], reference_solve(st, refs[1], facs[0][7], shifts[1], b_c, kr_c))
    return refs


@pytest.mark.parametrize("segments", [None, 16])
@pytest.mark.parametrize("vehicle", ["tensegrity", "prop_guard"])
def test_vector_block_lu_gives_the_scalar_numbers_bit_for_bit(segments, vehicle):
    """Factors, pivots, inverse pivots, single and paired Newton solves equal the scalar
    algorithm's to the bit on real Jacobians at four step sizes."""
    st, kk, cc = _matrices(segments, vehicle)
    rng = np.random.default_rng(4)
    for h in STEPS:
        refs = _check(st, kk, cc, h, rng)
        assert refs[0][0] == 0 and refs[1][0] == 0  # the sparse factors, checked entry by entry


@pytest.mark.parametrize("kind", ["zero pivot", "growth"])
def test_dense_fallback_is_taken_where_the_scalar_lu_declines(kind):
    """A node block that is singular on its own (zero pivot) or nearly so (growth past
    GROWTH_MAX): the kernels decline exactly where the reference does and solve with the dense
    LAPACK LU, bit for bit as its dense path; the next regular matrix is sparse again."""
    st, kk, cc = _matrices(None, "tensegrity")
    h = 1e-5
    first = 3 * int(st[0][0])  # the first node eliminated
    kk0, cc0 = kk.copy(), cc.copy()
    kk[first : first + 3, first : first + 3] = 0.0
    # S's block = shift I - C there: 0 (singular), or 1e-9 shift I (a tiny pivot, huge growth)
    scale = 1.0 if kind == "zero pivot" else 1.0 - 1e-9
    shift = kernels._MU_REAL / h
    cc[first : first + 3, first : first + 3] = shift * scale * np.eye(3)
    _check(st, kk, cc, h, np.random.default_rng(5), expect=(1, None))  # the real LU declines
    _check(st, kk0, cc0, h, np.random.default_rng(6), expect=(0, 0))
