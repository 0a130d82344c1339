"""Gaussian basis functions of the DMP forcing term, placed on the phase (Eq. 5.4, 5.13)."""

import math

import numpy as np


class GaussianBasis:
    """N Gaussians on the phase x, equally spaced in time over one timescale (Eq. 5.13).

    Eq. 5.4 is printed as exp(-(x - c_i) / sigma_i^2), without the square, which is not a
    Gaussian (it grows without bound for x < c_i). This basis uses the squared form

        Phi_i(x) = exp(-(x - c_i)^2 / (2 sigma_i^2)),

    with c_i = exp(-alpha_x * i / N) for i = 1..N (the grid tau_bar = 0 : tau/N : tau of
    Eq. 5.13 mapped through the canonical system, Eq. 5.2) and sigma_i = |c_i - c_{i-1}|. The
    last centre sits on the phase reached at t = tau, so the whole motion is covered.

    Attributes:
        centres: (N,) phase centres c_i, dimensionless, decreasing from near 1 to exp(-alpha_x).
        widths: (N,) standard deviations sigma_i, dimensionless.
    """

    def __init__(self, n_basis: int, alpha_x: float) -> None:
        """Place ``n_basis`` Gaussians for a canonical system of gain ``alpha_x``.

        Args:
            n_basis: number of basis functions N, >= 2.
            alpha_x: canonical system gain alpha_x of Eq. 5.2, > 0.

        Raises:
            ValueError: on a basis count below 2 or a non-positive gain.
        """
        if int(n_basis) != n_basis or n_basis < 2:
            raise ValueError(f'n_basis must be an integer >= 2, got {n_basis}')
        if not (math.isfinite(alpha_x) and alpha_x > 0.0):
            raise ValueError(f'alpha_x must be finite and > 0, got {alpha_x}')
        grid = np.exp(-alpha_x * np.arange(int(n_basis) + 1) / int(n_basis))
        self.centres = grid[1:].copy()
        self.widths = np.abs(grid[1:] - grid[:-1])
        self._neg_half_inv_var = -0.5 / self.widths ** 2

    @property
    def size(self) -> int:
        """Number of basis functions N."""
        return int(self.centres.size)

    def activations(self, phase: np.ndarray) -> np.ndarray:
        """Evaluate every Phi_i at every phase value.

        Args:
            phase: (P,) phase values x, dimensionless.

        Returns:
            (P, N) activations Phi_i(x_k).
        """
        phase = np.asarray(phase, dtype=float).reshape(-1, 1)
        return np.exp(self._neg_half_inv_var * (phase - self.centres) ** 2)

    def normalised(self, phase: np.ndarray) -> np.ndarray:
        """Evaluate the normalised activations Phi_i / sum_j Phi_j (the fractions of Eq. 5.11).

        Args:
            phase: (P,) phase values x, dimensionless.

        Returns:
            (P, N) rows that sum to one.
        """
        psi = self.activations(phase)
        # Far beyond the last centre every Gaussian underflows together; the floor keeps the
        # fraction finite (it tends to the last basis function there).
        return psi / np.maximum(psi.sum(axis=1, keepdims=True), 1e-300)

    def numerator_denominator(self, phase: float, weights_and_ones: np.ndarray) -> list:
        """Evaluate sum_i w_i Phi_i(x) per column and sum_i Phi_i(x) in one product.

        Args:
            phase: phase x, dimensionless.
            weights_and_ones: (N, D + 1) the weights with a trailing column of ones.

        Returns:
            D + 1 floats: the weighted sums per degree of freedom, then the plain sum.
        """
        diff = phase - self.centres
        psi = np.exp(self._neg_half_inv_var * (diff * diff))
        return (psi @ weights_and_ones).tolist()
