"""The continuous cantilevered pipe conveying fluid, linear, by Galerkin projection on beam modes.

Dimensionless equation (Païdoussis, *Fluid–Structure Interactions* vol. 1, §3.3), clamped at ξ = 0 and
free at ξ = 1, γ > 0 hanging:

    η'''' + [u² − γ(1 − ξ)] η'' + γ η' + 2 β^½ u η̇' + η̈ + α η̇'''' + σ η̇ = 0,

u = (M/EI)^½ U L, β = M/(M + m), γ = (M + m) g L³/EI, τ = (EI/(M + m))^½ t/L², α Kelvin–Voigt and σ
external damping. With η = Σ q_r φ_r (φ_r the clamped–free beam modes, λ_r the roots of
cos λ cosh λ = −1, ∫φ_r² = 1) the equation becomes q̈ + C q̇ + K q = 0 with

    C = 2 β^½ u B + α Λ + σ I,   K = Λ + (u² − γ) C₂ + γ D + γ B,

Λ = diag(λ_r⁴), B_sr = ∫φ_s φ_r', C₂_sr = ∫φ_s φ_r'', D_sr = ∫ξ φ_s φ_r'' (Gauss–Legendre
quadrature). The modes are evaluated in a form without cancellation at large λ (below). Solutions
q ∝ e^{λτ}: the pipe is unstable where some Re λ > 0; Im λ is the dimensionless frequency ω.
"""

from __future__ import annotations

import functools

import numpy as np

__all__ = ["beam_roots", "modes", "matrices", "eigenvalues", "N_MODES", "MAX_MODES"]

#: the most Galerkin modes: the beam roots' cosh(lambda) overflows float64 above lambda = 710
#: (mode 227), and the 600-point quadrature of the mode integrals loses orthonormality before mode 400
MAX_MODES = 226

N_MODES = 12
_QUADRATURE = 600


@functools.lru_cache(maxsize=8)
def beam_roots(n: int) -> np.ndarray:
    """The first n roots of cos λ cosh λ = −1 (λ₁ = 1.8751, λ₂ = 4.6941, ...), by Newton on
    cos λ + 1/cosh λ = 0 from (r − ½)π."""
    out = []
    for r in range(1, n + 1):
        lam = (r - 0.5) * np.pi
        for _ in range(50):
            f = np.cos(lam) + 1.0 / np.cosh(lam)
            df = -np.sin(lam) - np.tanh(lam) / np.cosh(lam)
            step = f / df
            lam -= step
            if abs(step) < 1e-15 * lam:
                break
        out.append(lam)
    return np.asarray(out)


def _mode_parts(lam: float, x: np.ndarray):
    """φ and its first two derivatives at x for root λ (not normalized).

    φ = cosh λx − cos λx − σ (sinh λx − sin λx), σ = (sinh λ − sin λ)/(cosh λ + cos λ), rewritten as
    φ = a e^{λ(x−1)} + b e^{−λx} − cos λx + σ sin λx with a = (e^{−λ} + cos λ + sin λ)/(1 + e^{−2λ} +
    2 e^{−λ} cos λ) and b = (1 + σ)/2, which has no cancellation of large terms."""
    e = np.exp(-lam)
    denom = 1.0 + e * e + 2.0 * e * np.cos(lam)
    a = (e + np.cos(lam) + np.sin(lam)) / denom
    sigma = (1.0 - e * e - 2.0 * e * np.sin(lam)) / denom  # (sinh − sin)/(cosh + cos), stably
    b = 0.5 * (1.0 + sigma)
    grow, decay = np.exp(lam * (x - 1.0)), np.exp(-lam * x)
    c, s = np.cos(lam * x), np.sin(lam * x)
    phi = a * grow + b * decay - c + sigma * s
    d1 = lam * (a * grow - b * decay + s + sigma * c)
    d2 = lam**2 * (a * grow + b * decay + c - sigma * s)
    return phi, d1, d2


@functools.lru_cache(maxsize=8)
def modes(n: int, points: int = _QUADRATURE):
    """(x, w, φ, φ', φ'') on Gauss–Legendre points of [0, 1]: arrays (points,), (points,), (n, points)."""
    t, w = np.polynomial.legendre.leggauss(points)
    x, w = 0.5 * (t + 1.0), 0.5 * w
    lams = beam_roots(n)
    parts = [_mode_parts(lam, x) for lam in lams]
    phi = np.array([p[0] for p in parts])
    norm = np.sqrt(phi**2 @ w)
    scale = 1.0 / norm[:, None]
    return (
        x,
        w,
        phi * scale,
        np.array([p[1] for p in parts]) * scale,
        np.array([p[2] for p in parts]) * scale,
    )


@functools.lru_cache(maxsize=8)
def _integrals(n: int):
    x, w, phi, d1, d2 = modes(n)
    B = (phi * w) @ d1.T
    C2 = (phi * w) @ d2.T
    D = (phi * w * x) @ d2.T
    lam4 = beam_roots(n) ** 4
    return B, C2, D, lam4


def matrices(u, beta, gamma, alpha=0.0, sigma=0.0, n: int = N_MODES):
    """(C, K) of q̈ + C q̇ + K q = 0 (module docstring)."""
    B, C2, D, lam4 = _integrals(n)
    Lam = np.diag(lam4)
    C = 2.0 * np.sqrt(beta) * u * B + alpha * Lam + sigma * np.eye(n)
    K = Lam + (u**2 - gamma) * C2 + gamma * D + gamma * B
    return C, K


def eigenvalues(u, beta, gamma, alpha=0.0, sigma=0.0, n: int = N_MODES) -> np.ndarray:
    """The 2n eigenvalues λ of the Galerkin system (q ∝ e^{λτ})."""
    C, K = matrices(u, beta, gamma, alpha, sigma, n)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-K, -C]])
    return np.linalg.eigvals(A)


def polynomial_matrices(par, n: int = N_MODES):
    """(M, C0, C1, K0, K1, K2) of M q̈ + C(u) q̇ + K(u) q = 0 with C(u) = C0 + u C1 and
    K(u) = K0 + u K1 + u² K2, traceable in the parameters `par` (a `PipeParams`; its u is unused):
    the Galerkin system of `matrices` in the form the sweep kernels of both pipes take."""
    import jax.numpy as jnp

    B, C2, D, lam4 = (jnp.asarray(a) for a in _integrals(n))
    Lam = jnp.diag(lam4)
    eye = jnp.eye(n)
    C0 = par.alpha * Lam + par.sigma * eye
    C1 = 2.0 * jnp.sqrt(par.beta) * B
    K0 = Lam - par.gamma * C2 + par.gamma * D + par.gamma * B
    return eye, C0, C1, K0, jnp.zeros((n, n)), C2
