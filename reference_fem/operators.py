"""Operators precomputed once from the basis: strain operator B, qp weights, lumped mass, stiffness.

A time step is then eps = B u (all quadrature points), a material update, f_int = B^T (w sigma).
Rows of B are ordered (qp, component) with qp = element * n_qp + local qp, so (B @ u).reshape(-1, ncomp)
gives the strains per point in Voigt order (engineering shear).

Locking remedies of the linear elements (assumed strain, applied to B, so the material laws see
the modified strain):
- quad1: the shear strain gamma_xy is replaced by its element mean (= the 1-point value, i.e.
  selective reduced integration of the shear term; removes shear locking in bending, no hourglass
  because the normal strains stay at 2x2 points).
- hex1: gamma_ij is averaged over the Gauss points sharing the third reference coordinate
  (gamma_xy constant in x, y but linear through z, etc.), and the volumetric strain is replaced by
  its element mean (B-bar / mean dilatation, for plastic incompressibility).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import LinearOperator, eigsh

from .mesh import FemMesh

# Voigt component -> list of (gradient direction, displacement component)
VOIGT = {
    2: [[(0, 0)], [(1, 1)], [(1, 0), (0, 1)]],
    3: [[(0, 0)], [(1, 1)], [(2, 2)], [(1, 0), (0, 1)], [(2, 1), (1, 2)], [(2, 0), (0, 2)]],
}


def element_gradients(fm: FemMesh) -> np.ndarray:
    """(n_el, n_qp, dim, n_local) physical gradients of the scalar shape functions."""
    return np.stack([fm.basis.basis[j][0].grad for j in range(fm.basis.Nbfun)], axis=-1).transpose(1, 2, 0, 3)


def element_values(fm: FemMesh) -> np.ndarray:
    """(n_el, n_qp, n_local) scalar shape function values."""
    return np.stack([np.asarray(fm.basis.basis[j][0]) for j in range(fm.basis.Nbfun)], axis=-1)


def qp_weights(fm: FemMesh) -> np.ndarray:
    """Integration weight per quadrature point (|J| w, times the thickness in 2D) [m^3]."""
    w = fm.basis.dx.ravel()
    return w * fm.thickness if fm.dim == 2 else w


def element_strain_matrices(fm: FemMesh) -> np.ndarray:
    """(n_el, n_qp, ncomp, n_local * dim) element B blocks, local DOF = dim * node + direction."""
    G = element_gradients(fm)
    ne, nq, dim, nl = G.shape
    comps = VOIGT[dim]
    Be = np.zeros((ne, nq, len(comps), nl, dim))
    for c, terms in enumerate(comps):
        for g, d in terms:
            Be[:, :, c, :, d] += G[:, :, g, :]
    Be = Be.reshape(ne, nq, len(comps), nl * dim)
    if fm.order == 1:
        _assumed_strain(Be, fm)
    return Be


def _group_mean(Be: np.ndarray, c: int, dx: np.ndarray, groups: np.ndarray) -> None:
    """Replace component c by its dx-weighted mean over the qps of each group (in place)."""
    for g in np.unique(groups):
        q = groups == g
        wq = dx[:, q] / dx[:, q].sum(axis=1, keepdims=True)
        Be[:, q, c, :] = np.einsum("eq,eqk->ek", wq, Be[:, q, c, :])[:, None, :]


def _assumed_strain(Be: np.ndarray, fm: FemMesh) -> None:
    dx = fm.basis.dx
    if fm.dim == 2:
        _group_mean(Be, 2, dx, np.zeros(fm.n_qp))
        return
    x = fm.qp[:fm.n_qp]                                           # element 0 (all elements are translates)
    rel = np.round((x - x.mean(axis=0)) / fm.h, 8)                # physical axes (the reference cell may be mirrored)
    for c, axis in ((3, 2), (4, 0), (5, 1)):                      # xy | z, yz | x, xz | y
        _group_mean(Be, c, dx, rel[:, axis])
    vol = Be[:, :, :3, :].sum(axis=2)
    wq = dx / dx.sum(axis=1, keepdims=True)
    vbar = np.einsum("eq,eqk->ek", wq, vol)[:, None, :]
    Be[:, :, :3, :] += (vbar - vol)[:, :, None, :] / 3.0


def element_dofs(fm: FemMesh) -> np.ndarray:
    """(n_el, n_local * dim) global DOFs in the local order of element_strain_matrices."""
    d = fm.dim
    return (d * fm.conn[:, :, None] + np.arange(d)).reshape(fm.n_elements, -1)


def strain_operator(fm: FemMesh) -> sp.csr_matrix:
    """Sparse B: (n_qp_total * ncomp, n_dofs)."""
    Be = element_strain_matrices(fm)
    ne, nq, nc, nd = Be.shape
    rows = np.broadcast_to(np.arange(ne * nq * nc).reshape(ne, nq, nc, 1), Be.shape)
    cols = np.broadcast_to(element_dofs(fm)[:, None, None, :], Be.shape)
    B = sp.csr_matrix((Be.ravel(), (rows.ravel(), cols.ravel())), shape=(ne * nq * nc, fm.n_dofs))
    B.eliminate_zeros()
    return B


def lumped_mass(fm: FemMesh, density_el: np.ndarray) -> np.ndarray:
    """Row-sum lumped mass per DOF [kg]: m_i = int rho N_i (positive for Lagrange tensor elements)."""
    N = element_values(fm)
    w = qp_weights(fm).reshape(N.shape[:2])
    m_el = np.einsum("eq,eqj->ej", w * density_el[:, None], N)
    m = np.bincount(fm.conn.ravel(), m_el.ravel(), minlength=fm.n_nodes)
    return np.repeat(m, fm.dim)


def block_diagonal(D_qp: np.ndarray) -> sp.bsr_matrix:
    """Block-diagonal sparse matrix from (n, k, k) blocks."""
    n = len(D_qp)
    return sp.bsr_matrix((D_qp, np.arange(n), np.arange(n + 1)), shape=(n * D_qp.shape[1],) * 2)


def stiffness(B: sp.csr_matrix, D_qp: np.ndarray, w: np.ndarray) -> sp.csr_matrix:
    """K = B^T blockdiag(w D) B."""
    return (B.T @ (block_diagonal(D_qp * w[:, None, None]) @ B)).tocsr()


def omega_max(K: sp.spmatrix, m: np.ndarray, free: np.ndarray) -> float:
    """Highest circular frequency of the free DOFs: sqrt(lambda_max(M^-1/2 K M^-1/2))."""
    Kf = K[free][:, free]
    s = 1.0 / np.sqrt(m[free])
    op = LinearOperator(Kf.shape, matvec=lambda x: s * (Kf @ (s * x)), dtype=float)
    if Kf.shape[0] < 3 or Kf.nnz == 0:        # too few free dofs for ARPACK, or nothing to strain
        return float(np.sqrt(max(np.linalg.eigvalsh(np.atleast_2d((s[:, None] * Kf.toarray() * s))).max(initial=0.0),
                                 0.0)))
    lam = eigsh(op, k=1, which="LA", tol=1e-10, return_eigenvectors=False)[0]
    return float(np.sqrt(lam))
