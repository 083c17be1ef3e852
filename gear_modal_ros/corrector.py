"""Compiled one-mesh corrector: the tracked eigenpairs from one small LU each.

For one mesh the hyper-matrix in the modal frame of A_0 is A~ = D + U C W^T (see
:mod:`incremental`), with D = diag(lambda_j - i r Omega), U = I (x) u~, W = I (x) w~ and C the
(2n+1) x (2n+1) Toeplitz matrix of the mesh stiffness harmonics c_(r-s) (r != s). An eigenpair
(lambda, x) of A~ is a null vector z = W^T x of the small matrix

    T(lambda) = I + diag(g(lambda)) C,    g_r(lambda) = sum_j w~_j u~_j / (lambda_j - i r Omega - lambda),

with x = -(D - lambda)^-1 U C z, and the left eigenvector is l = -conj((D - lambda)^-1 W) v with
v^H T(lambda) = 0. The residual of the full problem is exact in the small space,
A~ x - lambda x = -u~ (x) (C T(lambda) z), so convergence is judged on A~ itself.

Each label is corrected by residual inverse iteration (Neumaier 1985) with one LU of T(sigma)
at the Taylor prediction sigma: z <- z - T(sigma)^-1 T(lambda) z, v <- v - T(sigma)^-H
T(lambda)^H v, and lambda from the two-sided Rayleigh functional v^H T(lambda) z = 0 (Newton).
The contraction per step is O(|sigma - lambda|), tiny for a Taylor prediction; if it stalls,
T is refactored at the current lambda (then the iteration is Rayleigh-quotient-like).
A (2n+1)-sized LU costs as much as one LAPACK call but no Python overhead per label.
"""
from __future__ import annotations

import llvmlite.binding as ll
import numpy as np
from numba import njit, types
from numba.extending import get_cython_function_address


# LAPACK from scipy's Cython bindings, linked by symbol name so the compiled code can be cached.
# The C-order (R, R) array t is read by LAPACK as t^T, so getrs with trans 'T' solves t x = b,
# and t^H v = b is conj(solve_N(conj(b))).
_VP = types.voidptr
for _name in ('zgetrf', 'zgetrs'):
    ll.add_symbol(f'gear_modal_{_name}',
                  get_cython_function_address('scipy.linalg.cython_lapack', _name))
_zgetrf = types.ExternalFunction('gear_modal_zgetrf', types.void(*(_VP,) * 6))
_zgetrs = types.ExternalFunction('gear_modal_zgetrs', types.void(*(_VP,) * 9))


@njit(cache=True)
def _lu(t, ipiv, dims, info):
    """LU of t in place; False if singular or failed."""
    _zgetrf(dims.ctypes, dims.ctypes, t.ctypes, dims.ctypes, ipiv.ctypes, info.ctypes)
    return info[0] == 0


@njit(cache=True)
def _solve(t, ipiv, dims, info, b, trans_t, trans_n, adjoint):
    """b <- t^-1 b, or t^-H b when ``adjoint``, from the factors of :func:`_lu`."""
    one = dims.copy()
    one[0] = 1
    if adjoint:
        for i in range(b.shape[0]):
            b[i] = np.conj(b[i])
        _zgetrs(trans_n.ctypes, dims.ctypes, one.ctypes, t.ctypes, dims.ctypes, ipiv.ctypes,
                b.ctypes, dims.ctypes, info.ctypes)
        for i in range(b.shape[0]):
            b[i] = np.conj(b[i])
    else:
        _zgetrs(trans_t.ctypes, dims.ctypes, one.ctypes, t.ctypes, dims.ctypes, ipiv.ctypes,
                b.ctypes, dims.ctypes, info.ctypes)


@njit(cache=True)
def _g(lam0, kk, omega, qp, pp, lam, g, dg, h, a):
    """At lambda, per harmonic r: g_r, g'_r, h_r = sum_j |u~_j|^2 |d_rj|^2 and
    a_r = sum_j |u~_j|^2 d_rj, with d_rj = 1 / (lambda_j - i r Omega - lambda)."""
    for r in range(kk.shape[0]):
        s0 = 0j
        s1 = 0j
        s2 = 0.0
        s3 = 0j
        for j in range(lam0.shape[0]):
            d, den = _recip(lam0[j], kk[r] * omega, lam)
            qd = qp[j] * d
            s0 += qd
            s1 += qd * d
            s2 += pp[j] * den
            s3 += pp[j] * d
        g[r] = s0
        dg[r] = s1
        h[r] = s2
        a[r] = s3


@njit(cache=True)
def _matvec(c, z, out):
    m = c.shape[0]
    for i in range(m):
        acc = 0j
        for k in range(m):
            acc += c[i, k] * z[k]
        out[i] = acc


@njit(cache=True)
def _normalise(v):
    acc = 0.0
    for i in range(v.shape[0]):
        acc += v[i].real * v[i].real + v[i].imag * v[i].imag
    nv = np.sqrt(acc)
    if nv > 0.0:
        for i in range(v.shape[0]):
            v[i] /= nv
    return nv


@njit(cache=True)
def _factor(lam0, kk, omega, qp, pp, c, lam, g, dg, h, av, t, piv, dims, info):
    """g etc. at lambda (:func:`_g`) and the LU of T(lambda) = I + diag(g) C into t."""
    _g(lam0, kk, omega, qp, pp, lam, g, dg, h, av)
    R = g.shape[0]
    for i in range(R):
        for k in range(R):
            t[i, k] = g[i] * c[i, k]
        t[i, i] += 1.0
    return _lu(t, piv, dims, info)


@njit(cache=True)
def _recip(lam0_j, kr_omega, lam):
    """1 / (lambda_j - i r Omega - lambda), by hand (numba's complex division rescales)."""
    re = lam0_j.real - lam.real
    im = lam0_j.imag - kr_omega - lam.imag
    den = 1.0 / (re * re + im * im)
    return complex(re * den, -im * den), den


@njit(cache=True)
def _inverse_step(lam0, kk, omega, q, p, c, x, lam, t, piv, dims, info, trans_t, trans_n, y, w,
                  cw):
    """y = (A~ - lambda)^-1 x by Woodbury with the factors of T(lambda) in t: y0 = (D -
    lambda)^-1 x, y = y0 - (D - lambda)^-1 u~ (x) C T^-1 W^T y0. Returns (y^H x, y^H y); as
    (A~ - lambda) y = x, lambda + y^H x / y^H y is the Rayleigh quotient of y."""
    R, s = x.shape
    for r in range(R):
        acc = 0j
        for j in range(s):
            d, _ = _recip(lam0[j], kk[r] * omega, lam)
            y[r, j] = d * x[r, j]
            acc += q[j] * y[r, j]
        w[r] = acc
    _solve(t, piv, dims, info, w, trans_t, trans_n, False)
    _matvec(c, w, cw)
    num = 0j
    yy = 0.0
    for r in range(R):
        for j in range(s):
            d, _ = _recip(lam0[j], kk[r] * omega, lam)
            y[r, j] -= d * p[j] * cw[r]
            num += np.conj(y[r, j]) * x[r, j]
            yy += y[r, j].real * y[r, j].real + y[r, j].imag * y[r, j].imag
    return num, yy


@njit(cache=True)
def _start(lam0, kk, omega, q, p, qp, pp, c, x0, sigma, g, dg, h, av, t, piv, dims, info,
           trans_t, trans_n, z, w, cw):
    """LU of T(sigma) into t and one inverse-iteration step y from x0: z = W^T y (unit).
    Returns the Rayleigh-quotient shift of y (NaN if T(sigma) is singular or y vanishes)."""
    R, s = x0.shape
    if not _factor(lam0, kk, omega, qp, pp, c, sigma, g, dg, h, av, t, piv, dims, info):
        return complex(np.nan, 0.0)
    y = np.empty((R, s), dtype=np.complex128)
    num, yy = _inverse_step(lam0, kk, omega, q, p, c, x0, sigma, t, piv, dims, info, trans_t,
                            trans_n, y, w, cw)
    for r in range(R):
        acc = 0j
        for j in range(s):
            acc += q[j] * y[r, j]
        z[r] = acc
    if not yy > 0 or _normalise(z) == 0.0:
        return complex(np.nan, 0.0)
    return num / yy


@njit(cache=True)
def _residual_steps(lam0, kk, omega, qp, pp, pn, c, lam, steps, tol, g, dg, h, av, t, piv,
                    dims, info, trans_t, trans_n, z, v, cz, w, cw):
    """Residual inverse iteration on (lambda, z, v) with the factors in t (see module
    docstring). Returns (lambda, residual)."""
    R = z.shape[0]
    res = np.inf
    for _step in range(steps):
        # lambda from v^H T(lambda) z = 0: Newton on the two-sided Rayleigh functional,
        # safeguarded by the one-sided Rayleigh quotient of the full vector x(z):
        # x^H (A~ - lambda) x = sum_r conj(a_r Cz_r) (C T z)_r
        _matvec(c, z, cz)
        for it in range(4):
            _g(lam0, kk, omega, qp, pp, lam, g, dg, h, av)
            f = 0j
            df = 0j
            for r in range(R):
                w[r] = z[r] + g[r] * cz[r]
                f += np.conj(v[r]) * w[r]
                df += np.conj(v[r]) * dg[r] * cz[r]
            dl = f / df if df != 0 else complex(np.inf, 0.0)
            if it == 0:
                _matvec(c, w, cw)
                num = 0j
                xx = 0.0
                for r in range(R):
                    num += np.conj(av[r] * cz[r]) * cw[r]
                    xx += h[r] * (cz[r].real * cz[r].real + cz[r].imag * cz[r].imag)
                drq = num / xx if xx > 0 else 0j
                if not abs(dl) <= 10.0 * abs(drq) + 1e-14 * (abs(lam) + omega):
                    lam += drq                # the functional is not to be trusted yet
                    break
            if abs(dl) <= 1e-15 * (abs(lam) + omega):
                break
            lam -= dl
        _g(lam0, kk, omega, qp, pp, lam, g, dg, h, av)
        # w = T(lambda) z; the full residual is -u~ (x) C w and ||x||^2 = sum h_r |Cz_r|^2
        xn = 0.0
        for r in range(R):
            w[r] = z[r] + g[r] * cz[r]
            xn += h[r] * (cz[r].real * cz[r].real + cz[r].imag * cz[r].imag)
        _matvec(c, w, cw)
        rn = 0.0
        for r in range(R):
            rn += cw[r].real * cw[r].real + cw[r].imag * cw[r].imag
        res = pn * np.sqrt(rn / xn) / (abs(lam) + omega) if xn > 0 else np.inf
        if not res < tol:
            _update_null_vectors(c, g, t, piv, dims, info, trans_t, trans_n, z, v, w, cw)
        else:
            break
    return lam, res


@njit(cache=True)
def _update_null_vectors(c, g, t, piv, dims, info, trans_t, trans_n, z, v, w, cw):
    """z <- z - t^-1 T(lambda) z (w holds T(lambda) z on entry), v <- v - t^-H T(lambda)^H v
    with T(lambda)^H v = v + C^H (conj(g) v); both renormalised (z may be None: v only)."""
    R = v.shape[0]
    if z is not None:
        _solve(t, piv, dims, info, w, trans_t, trans_n, False)
        for r in range(R):
            z[r] -= w[r]
        _normalise(z)
    for r in range(R):
        w[r] = np.conj(g[r]) * v[r]
    for i in range(R):
        acc = 0j
        for k in range(R):
            acc += np.conj(c[k, i]) * w[k]
        cw[i] = v[i] + acc
    _solve(t, piv, dims, info, cw, trans_t, trans_n, True)
    for r in range(R):
        v[r] -= cw[r]
    _normalise(v)


@njit(cache=True)
def _rqi(lam0, kk, omega, q, p, qp, pp, c, x0, sigma, max_lu, tol, g, dg, h, av, t, piv, dims,
         info, trans_t, trans_n, z, v, cz, w, cw):
    """Rayleigh-quotient iteration in the full space (each step one LU of T), the robust
    fallback when the prediction is poor. Leaves z = W^T x and the left null vector v.
    Returns (lambda, residual, LU count)."""
    R, s = x0.shape
    x = x0.copy()
    y = np.empty((R, s), dtype=np.complex128)
    nx = _normalise(x.ravel())
    lam = sigma
    res = np.inf
    n_lu = 0
    if nx == 0.0:
        return lam, res, n_lu
    for it in range(max_lu):
        if not _factor(lam0, kk, omega, qp, pp, c, lam, g, dg, h, av, t, piv, dims, info):
            break
        n_lu += 1
        num, yy = _inverse_step(lam0, kk, omega, q, p, c, x, lam, t, piv, dims, info, trans_t,
                                trans_n, y, w, cw)
        if not yy > 0:
            break
        lam = lam + num / yy                   # y^H (A~ - lambda) y = y^H x
        ny = np.sqrt(yy)
        # residual of (lambda, x = y / ||y||): (D - lambda) x + u~ (x) C W^T x
        for r in range(R):
            acc = 0j
            for j in range(s):
                x[r, j] = y[r, j] / ny
                acc += q[j] * x[r, j]
            z[r] = acc
        _matvec(c, z, cz)
        rn = 0.0
        for r in range(R):
            for j in range(s):
                e = (lam0[j] - 1j * kk[r] * omega - lam) * x[r, j] + p[j] * cz[r]
                rn += e.real * e.real + e.imag * e.imag
        res = np.sqrt(rn) / (abs(lam) + omega)
        if it >= 1 and res < tol:
            break
    # left null vector of T(lambda) from the last factors: one inverse-iteration step, then
    # two residual corrections at the final lambda
    if n_lu:
        v[:] = 1.0
        _solve(t, piv, dims, info, v, trans_t, trans_n, True)
        _normalise(v)
        _g(lam0, kk, omega, qp, pp, lam, g, dg, h, av)
        for _ in range(2):
            _update_null_vectors(c, g, t, piv, dims, info, trans_t, trans_n, None, v, w, cw)
    _normalise(z)
    return lam, res, n_lu


@njit(cache=True)
def correct(lam0, kk, omega, q, p, c, sigma, x0, tol, max_steps, max_lu):
    """Correct B eigenpairs of A~ (one mesh) from predictions.

    lam0 (s,) time-invariant eigenvalues (1/s), kk (R,) harmonics k as floats, omega (rad/s),
    q = w~ (s,), p = u~ (s,), c (R, R) harmonic coupling C, sigma (B,) predicted eigenvalues,
    x0 (B, R, s) start vectors (modal frame), tol on the relative residual. Each eigenpair gets
    ``max_steps`` residual-inverse steps on one LU at sigma; if that does not converge,
    Rayleigh-quotient iteration from (sigma, x0) with at most ``max_lu`` LUs.

    Returns lam (B,), x and l (B, R, s) unit right/left eigenvectors (modal frame), res (B,)
    relative residual ||A~ x - lambda x|| / (||x|| (|lambda| + Omega)), lus (B,) LU count.
    """
    B, R, s = x0.shape
    qp = q * p
    pp = (p * np.conj(p)).real
    pn = np.sqrt(pp.sum())
    lam_out = np.empty(B, dtype=np.complex128)
    x_out = np.zeros((B, R, s), dtype=np.complex128)
    l_out = np.zeros((B, R, s), dtype=np.complex128)
    res_out = np.full(B, np.inf)
    lus = np.zeros(B, dtype=np.int64)
    g = np.empty(R, dtype=np.complex128)
    dg = np.empty(R, dtype=np.complex128)
    h = np.empty(R)
    av = np.empty(R, dtype=np.complex128)
    t = np.empty((R, R), dtype=np.complex128)
    piv = np.empty(R, dtype=np.int32)
    dims = np.array([R], dtype=np.int32)
    info = np.zeros(1, dtype=np.int32)
    trans_t = np.array([ord('T')], dtype=np.uint8)
    trans_n = np.array([ord('N')], dtype=np.uint8)
    z = np.empty(R, dtype=np.complex128)
    v = np.empty(R, dtype=np.complex128)
    cz = np.empty(R, dtype=np.complex128)
    w = np.empty(R, dtype=np.complex128)
    cw = np.empty(R, dtype=np.complex128)
    for b in range(B):
        lam = sigma[b]
        res = np.inf
        shift = _start(lam0, kk, omega, q, p, qp, pp, c, x0[b], lam, g, dg, h, av, t, piv, dims,
                       info, trans_t, trans_n, z, w, cw)
        if not np.isnan(shift.real):
            lus[b] = 1
            # the start is one inverse-iteration step from x0 at sigma, lambda its Rayleigh
            # quotient; the left start one inverse-iteration step from ones
            lam = lam + shift
            v[:] = 1.0
            _solve(t, piv, dims, info, v, trans_t, trans_n, True)
            _normalise(v)
            lam, res = _residual_steps(lam0, kk, omega, qp, pp, pn, c, lam, max_steps, tol, g,
                                       dg, h, av, t, piv, dims, info, trans_t, trans_n, z, v,
                                       cz, w, cw)
        if not res < tol:
            lam, res, n_lu = _rqi(lam0, kk, omega, q, p, qp, pp, c, x0[b], sigma[b], max_lu,
                                  tol, g, dg, h, av, t, piv, dims, info, trans_t, trans_n, z, v,
                                  cz, w, cw)
            lus[b] += n_lu
        res_out[b] = res
        lam_out[b] = lam
        # full vectors: x = -(D - lambda)^-1 u~ (C z), l = -conj((D - lambda)^-1 w~) v
        _matvec(c, z, cz)
        for r in range(R):
            for j in range(s):
                d, _ = _recip(lam0[j], kk[r] * omega, lam)
                x_out[b, r, j] = -d * p[j] * cz[r]
                l_out[b, r, j] = -v[r] * np.conj(d * q[j])
        _normalise(x_out[b].ravel())
        _normalise(l_out[b].ravel())
    return lam_out, x_out, l_out, res_out, lus
