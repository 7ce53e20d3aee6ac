"""
FORC surfaces F(alpha, beta) = f_alpha - f_alpha,beta (eq. 2.10) of the discrete Preisach model.

The surface lives on a triangular grid whose alpha and beta nodes coincide (F = 0 on the
diagonal). Three interpolations:
- ``bilinear`` (eq. 3.1, the thesis's): four nodes per cell, the three valid ones in
  cells on the diagonal;
- ``density``: F as the exact integral of a density constant on each grid cell (the
  densities follow from the nodes' second differences): exact for a grid-cell
  (hysteron-grid) model such as a least-squares identification;
- ``bicubic`` (default): an interpolating bicubic spline of F mirrored across the
  diagonal (F is even in alpha - beta to second order there, so the mirror keeps it
  smooth), stored as one bicubic polynomial per cell: the most accurate of the three
  between the nodes while the density is no narrower than the grid step
  (benchmarks/forc_interpolation.py measures all three against fine hysteron grids).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence

import numpy as np

INTERPOLATIONS = ("bicubic", "density", "bilinear")


class ModelError(ValueError):
    """A surface, grid or model file that cannot be used; the message says what and where."""


# --------------------------------------------------------------------------------------
# Surfaces
# --------------------------------------------------------------------------------------
class ForcSurface:
    """F(alpha, beta) on nodes t_0 < ... < t_N (alpha and beta share the nodes)."""

    def __init__(self, nodes: Sequence[float], forc: np.ndarray, interpolation: str = "bicubic",
                 where: str = "FORC surface"):
        t = np.asarray(nodes, dtype=float)
        f = np.array(forc, dtype=float)
        n = t.size
        if n < 2 or np.any(np.diff(t) <= 0.0):
            raise ModelError(f"{where}: nodes must be >= 2 strictly increasing temperatures")
        if f.shape != (n, n):
            raise ModelError(f"{where}: forc must be {n} x {n} (alpha x beta), got {f.shape}")
        if interpolation not in INTERPOLATIONS:
            raise ModelError(f"{where}: interpolation '{interpolation}' is not one of "
                             f"{INTERPOLATIONS}")
        for i in range(n):
            for j in range(i):
                if not math.isfinite(f[i, j]):
                    raise ModelError(f"{where}: hole at alpha={t[i]:g}, beta={t[j]:g} (F is "
                                     f"{f[i, j]})")
            f[i, i] = 0.0
            f[i, i + 1:] = np.nan
        self.nodes = t
        self.forc = f
        self.interpolation = interpolation
        self._t = t.tolist()
        self._h = np.diff(t).tolist()
        self._n = n
        self._uniform = bool(np.allclose(np.diff(t), t[1] - t[0]))
        self._step = float(t[1] - t[0])
        self._f = [[float(v) for v in row] for row in np.nan_to_num(f)]
        if interpolation == "density":
            self._prepare_density()
        elif interpolation == "bicubic":
            self._prepare_bicubic()

    # One bicubic polynomial per cell, from the mirrored interpolating spline.
    _HERMITE = np.array([[1, 0, 0, 0], [0, 0, 1, 0], [-3, 3, -2, -1], [2, -2, 1, 1]], dtype=float)

    def _prepare_bicubic(self) -> None:
        from scipy.interpolate import RectBivariateSpline

        t = self.nodes
        if t.size < 4:
            raise ModelError("bicubic interpolation needs at least 4 nodes")
        full = np.where(np.isnan(self.forc), self.forc.T, self.forc)
        spline = RectBivariateSpline(t, t, full, kx=3, ky=3, s=0)
        m = self._HERMITE
        coeffs = []
        for i in range(t.size - 1):
            row = []
            for j in range(i + 1):
                x = np.array([t[i], t[i], t[i + 1], t[i + 1]])
                y = np.array([t[j], t[j + 1], t[j], t[j + 1]])
                hx, hy = t[i + 1] - t[i], t[j + 1] - t[j]
                f, fx, fy, fxy = (spline(x, y, dx=dx, dy=dy, grid=False) for dx, dy in
                                  ((0, 0), (1, 0), (0, 1), (1, 1)))
                fx, fy, fxy = fx * hx, fy * hy, fxy * hx * hy
                k = np.array([[f[0], f[1], fy[0], fy[1]], [f[2], f[3], fy[2], fy[3]],
                              [fx[0], fx[1], fxy[0], fxy[1]], [fx[2], fx[3], fxy[2], fxy[3]]])
                a = m @ k @ m.T  # a[p][q]: coefficient of x^p y^q
                row.append([[float(v) for v in r] for r in a])
            coeffs.append(row)
        self._bicubic = coeffs

    # The cell densities of the 'density' interpolation and their partial sums.
    def _prepare_density(self) -> None:
        n, f, h = self._n, self._f, self._h
        m = n - 1  # cells per axis
        nu = [2.0 * f[p + 1][p] / h[p] ** 2 for p in range(m)]
        mu = [[0.0] * m for _ in range(m)]
        for p in range(m):
            for q in range(p):
                mu[p][q] = (f[p + 1][q] - f[p][q] - f[p + 1][q + 1] + f[p][q + 1]) / (h[p] * h[q])
        col = [[0.0] * m for _ in range(m)]  # col[i][j] = sum_{q=j+1}^{i-1} mu[i][q] h_q
        row = [[0.0] * m for _ in range(m)]  # row[i][j] = sum_{p=j+1}^{i-1} mu[p][j] h_p
        for i in range(m):
            for j in range(i):
                col[i][j] = sum(mu[i][q] * h[q] for q in range(j + 1, i))
                row[i][j] = sum(mu[p][j] * h[p] for p in range(j + 1, i))
        self._nu, self._mu, self._col, self._row = nu, mu, col, row

    @property
    def density(self) -> tuple[np.ndarray, np.ndarray]:
        """(mu[p, q] of the rectangular cells, nu[p] of the diagonal triangles), 1/K^2."""
        if self.interpolation != "density":
            self._prepare_density()
        return np.array(self._mu), np.array(self._nu)

    def _cell(self, x: float) -> int:
        if self._uniform:
            i = int((x - self._t[0]) / self._step)
        else:
            i = bisect.bisect_right(self._t, x) - 1
        return min(max(i, 0), self._n - 2)

    def __call__(self, alpha: float, beta: float) -> float:
        """F(alpha, beta) for beta <= alpha inside the grid (callers clamp)."""
        if alpha <= beta:
            return 0.0
        i, j = self._cell(alpha), self._cell(beta)
        t, h, f = self._t, self._h, self._f
        if self.interpolation == "bicubic":
            x = (alpha - t[i]) / h[i]
            y = (beta - t[j]) / h[j]
            c0, c1, c2, c3 = self._bicubic[i][j]
            return ((((c3[3] * y + c3[2]) * y + c3[1]) * y + c3[0]) * x
                    + (((c2[3] * y + c2[2]) * y + c2[1]) * y + c2[0])) * x * x + \
                (((c1[3] * y + c1[2]) * y + c1[1]) * y
                 + c1[0]) * x + (((c0[3] * y + c0[2]) * y + c0[1]) * y + c0[0])
        if self.interpolation == "density":
            if i == j:
                d = alpha - beta
                return self._nu[i] * d * d * 0.5
            a = alpha - t[i]
            b = t[j + 1] - beta
            return (f[i][j + 1] + a * self._col[i][j] + 0.5 * self._nu[i] * a * a
                    + b * self._row[i][j] + 0.5 * self._nu[j] * b * b + self._mu[i][j] * a * b)
        if i == j:
            return f[i + 1][i] * (alpha - beta) / h[i]
        x = (alpha - t[i]) / h[i]
        y = (beta - t[j]) / h[j]
        return (f[i][j] * (1 - x) * (1 - y) + f[i + 1][j] * x * (1 - y)
                + f[i][j + 1] * (1 - x) * y + f[i + 1][j + 1] * x * y)


def forc_from_density(nodes: Sequence[float], density) -> np.ndarray:
    """
    Return the FORC nodes F(t_a, t_b) of a density mu(alpha, beta) by 2-D quadrature.

    For synthetic models and tests: the integral over the triangle {t_b <= beta <=
    alpha <= t_a}, with a 40-point Gauss rule per cell.
    """
    t = np.asarray(nodes, dtype=float)
    n = t.size
    g, w = np.polynomial.legendre.leggauss(40)
    cell = np.zeros((n - 1, n - 1))
    for p in range(n - 1):
        a_pts = t[p] + (g + 1) / 2 * (t[p + 1] - t[p])
        a_w = w / 2 * (t[p + 1] - t[p])
        for q in range(p + 1):
            b_pts = t[q] + (g + 1) / 2 * (t[q + 1] - t[q])
            b_w = w / 2 * (t[q + 1] - t[q])
            A, B = np.meshgrid(a_pts, b_pts, indexing="ij")
            values = density(A, B) * (A >= B)
            cell[p, q] = np.einsum("i,j,ij->", a_w, b_w, values)
    forc = np.full((n, n), np.nan)
    for a in range(n):
        for b in range(a + 1):
            forc[a, b] = cell[b:a, b:a][np.tril_indices(a - b)].sum() if a > b else 0.0
    return forc
