"""Polynomials of the orientation error and the box parameters, evaluated on an angle grid x every box vertex.

The search's numeric scans (:func:`verify.formation.kit.scan_band`, the input-limit scans, the two-sided
bands of :mod:`verify.formation.bands`) all ask for the same thing: an expression that is polynomial in
``sin e``, ``cos e`` and multilinear in the parameters, at many angles and at every vertex of the parameter
box. Recast exactly (:func:`hybrid.recast.recast_polynomial`), its values are two matrix products.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from threadpoolctl import threadpool_limits

from proofs.polynomial import Polynomial

from .internal import InternalModel

__all__ = ["VertexScan", "vertex_array", "box_vertices", "single_threaded_blas"]


def single_threaded_blas():
    """A context in which numpy's BLAS runs on one thread.

    The scans are thousands of small products (a few hundred angles by a block of vertices): OpenBLAS's
    worker threads cost more to wake and spin than they save. Measured on three_robots' check-composition
    (2 cores): 10.3 s CPU and 9.2 s wall with the default threads, 7.9 s and 7.9 s on one; the certificates are
    the same files (a product's entries are summed in the same order whatever the threads).
    """
    return threadpool_limits(limits=1, user_api="blas")


class VertexScan:
    """An expression of ``e`` (through sin/cos) and the box parameters on an angle grid x every box vertex.

    The expression is recast exactly as :math:`\\sum_{t,k} C_{tk}\\, s^{a_t} c^{b_t}\\, p^{\\alpha_k}`
    (:func:`hybrid.recast.recast_polynomial`), so its values are two matrix products: per block of vertices
    the angle monomials' coefficients at each vertex, :math:`A = C\\, P` (angle monomials x parameter
    monomials, times parameter monomials x vertices, independent of the grid), then (angle grid x angle
    monomials) :math:`A`. There are far fewer angle monomials than parameter monomials, so this order costs
    a fraction of multiplying the grid by :math:`C` first.
    """

    #: grid x vertices elements per block (2 MiB of float64: the products stay in cache)
    BLOCK = 1 << 18

    def __init__(self, poly: Polynomial, verts: np.ndarray):
        angles: dict[tuple, int] = {}
        monos: dict[tuple, int] = {}
        entries = []
        for mono, coef in poly.items():
            t = angles.setdefault(tuple(mono[:2]), len(angles))
            k = monos.setdefault(tuple(mono[2:]), len(monos))
            entries.append((t, k, float(coef)))
        self.coef = np.zeros((max(len(angles), 1), max(len(monos), 1)))
        for t, k, c in entries:
            self.coef[t, k] += c
        self.angle_exp = np.array(list(angles) or [(0, 0)], dtype=float)
        self.param_exp = np.array(list(monos) or [(0,) * verts.shape[1]], dtype=float).reshape(-1, verts.shape[1])
        self.verts = verts

    @classmethod
    def of(cls, model: InternalModel, expr, verts: np.ndarray):
        return cls(model.polynomial(expr), verts)

    def angle_basis(self, es: np.ndarray) -> np.ndarray:
        """(grid x angle monomials): :math:`\\sin^{a_t} e\\, \\cos^{b_t} e` at every angle."""
        s, c = np.sin(es)[:, None], np.cos(es)[:, None]
        return s ** self.angle_exp[:, 0] * c ** self.angle_exp[:, 1]

    def coefficients(self, part: np.ndarray) -> np.ndarray:
        """(angle monomials x vertices): each angle monomial's coefficient at every vertex of ``part``."""
        return self.coef @ self.monomials(part)

    def blocks(self, n_grid: int):
        """``(start, angle monomials x vertices of the block)``: :meth:`coefficients` block by block, sized so
        that a grid of ``n_grid`` angles times a block stays in cache."""
        step = max(1, self.BLOCK // max(n_grid, 1))
        for start in range(0, len(self.verts), step):
            yield start, self.coefficients(self.verts[start:start + step])

    def monomials(self, part: np.ndarray) -> np.ndarray:
        """(parameter monomials x vertices): every monomial at every vertex of ``part``.

        Built by multiplying each monomial's row by the coordinates it contains, in the parameter order:
        the same floats as the product of ``p**e`` over every monomial and parameter (``p**0 = 1`` and
        ``p**1 = p`` exactly), with ``pow`` only where an exponent exceeds 1.
        """
        mono = np.ones((len(self.param_exp), len(part)))
        for i in range(part.shape[1]):
            exps = self.param_exp[:, i]
            linear, higher = exps == 1, exps > 1
            if linear.any():
                mono[linear] *= part[:, i]  # p**1.0 is p exactly
            if higher.any():
                mono[higher] *= part[:, i][None, :] ** exps[higher][:, None]
        return mono


def vertex_array(model: InternalModel) -> np.ndarray:
    """The box's vertices (the order of :func:`proofs.formation_claims.vertices`) as floats."""
    return box_vertices(tuple(model.box)).copy()


@lru_cache(maxsize=64)
def box_vertices(box) -> np.ndarray:
    sides = [(float(lo),) if lo == hi else (float(lo), float(hi)) for lo, hi in box]
    grids = np.meshgrid(*[np.array(s) for s in sides], indexing="ij")
    return np.stack([g.ravel() for g in grids], axis=-1).reshape(-1, len(box))
