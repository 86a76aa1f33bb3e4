r"""Dynamic mode decomposition (DMD) of snapshot sequences: the Koopman analysis of thesis §5.5.

Data: $m$ snapshots $x_0, \dots, x_{m-1} \in \mathbb{R}^n$ taken $\Delta t$ apart, the columns of an
$n \times m$ matrix (time runs along the columns; for the tube, a column is the stacked centreline
$[x; y; z]$ of (5.25)). With $X = [x_0 \dots x_{m-2}]$ and $Y = [x_1 \dots x_{m-1}]$ every method looks
for a linear map $A$ with $Y \approx AX$ and returns its eigenvalues $\lambda_j$ (approximate Koopman
eigenvalues) and modes $\phi_j$ (approximate Koopman modes, (5.12)), with amplitudes $b_j$ such that

$$ x_k \approx \sum_j b_j \lambda_j^k \phi_j, \qquad k = 0, \dots, m-1. $$

Three methods (`DMDSettings.method`):

**companion**: the thesis's Arnoldi method (5.13)-(5.22) (Ruhe 1984; Rowley et al. 2009). With the
Krylov matrix $\mathcal K = X$ (5.14) (the thesis numbers its $m+1$ snapshots $x_0..x_m$; here the
last of the $m$ snapshots, $x_{m-1}$, plays the role of its $x_m$), solve the normal equations (5.22)
$(\mathcal K^T\mathcal K)\,c = \mathcal K^T x_{m-1}$ for the coefficients $c$ of the best approximation
$x_{m-1} \approx \mathcal K c$ (residual $r \perp$ the columns of $\mathcal K$, (5.16), (5.21)); form the
$(m-1) \times (m-1)$ companion matrix $C$ (5.17) (ones on the subdiagonal, $c$ in the last column), so
that $Y = \mathcal K C + r e^T$ (5.18). Its eigenvalues are the $m-1$ Ritz values. The thesis's Ritz
vectors $\mathcal K u$ (5.20) have an arbitrary scale; following Rowley et al. (2009) they are scaled
with the Vandermonde matrix $T_{jk} = \lambda_j^k$ ($j, k = 0..m-2$) of the Ritz values, whose rows are
left eigenvectors of $C$ ($TC = \Lambda T$): $V = \mathcal K T^{-1}$, so that $\mathcal K = VT$, i.e.
$x_k = \sum_j \lambda_j^k v_j$ exactly for $k \le m-2$ (and up to $r$ for $k = m-1$). Only then does
sorting by $\lVert v_j\rVert$ (§5.5.2) mean something. The method is not truncated (always $m-1$ Ritz
values), and the normal equations square the condition number of $\mathcal K$: (5.22) is implemented as
written (a least-squares solve would be the stable alternative, and is exactly what `svd` is), and
`cond` is reported so that `warnings_for` can say when the Ritz values are not to be trusted.

**svd**: projected DMD (Schmid 2010), PyDMD's `DMD(exact=False)`. With the (truncated) SVD
$X \approx U_r S_r V_r^*$: $\tilde A = U_r^* Y V_r S_r^{-1}$, $\tilde A W = W \Lambda$, modes
$\Phi = U_r W$.

**exact**: exact DMD (Tu et al. 2014), PyDMD's `DMD(exact=True)`: the same $\tilde A$, modes
$\Phi = Y V_r S_r^{-1} W$ (PyDMD does not divide by $\lambda$; neither do we: the scale goes into $b$).

For svd/exact the amplitudes are the least-squares fit of $x_0$ by the modes, $b = \Phi^+ x_0$ (PyDMD's
`np.linalg.lstsq(modes, x_0)`); for svd, whose $U_r$ has orthonormal columns, that is
$b = W^{-1}U_r^* x_0$, solved as such. When $X$ has full column rank, untruncated svd-DMD and the companion
method give the same eigenvalues: $X^+Y = C$ (the first $m-2$ columns of $Y$ are columns of $X$)
and $C = (VS^{-1})\,\tilde A\,(VS^{-1})^{-1}$.

Conventions of the result (the same for the three methods):
- `modes[:, j]` has unit 2-norm; `amplitudes[j]` carries the scale, so $x_k \approx
  \sum_j$ `amplitudes[j] * eigenvalues[j]**k * modes[:, j]` (`reconstruct`). For companion the modes are
  $v_j/\lVert v_j\rVert$ and the amplitudes $\lVert v_j\rVert$ (real, positive); for svd/exact the modes
  are $\phi_j/\lVert\phi_j\rVert$ and the amplitudes $b_j\lVert\phi_j\rVert$.
- `mode_norms[j] = |amplitudes[j]|`: $\lVert v_j\rVert$ (companion), $|b_j|\,\lVert\phi_j\rVert$
  (svd/exact), the size of mode $j$ in $x_0$.
- everything has the fixed length $r_{\max} = m-1$ (so trials of one shape vmap together); entries
  beyond `rank` are NaN; modes are sorted by descending `mode_norms`.

Numerics. svd/exact first compress the snapshots with a thin QR, $[x_0 \dots x_{m-1}] = QR$ (so
$X = QR_X$, $Y = QR_Y$ with $R_X = R[:, :-1]$, $R_Y = R[:, 1:]$), and work with the small $R$: the SVD
of $X$ is $Q\,\mathrm{svd}(R_X)$, $\tilde A = U_R^T R_Y V_r S_r^{-1}$, $\Phi = Q\Phi_R$ and
$\Phi^+x_0 = \Phi_R^+ R[:, 0]$ ($Q$ has orthonormal columns). This is backward stable and gives the
same numbers as the textbook formulas to rounding. Directions with singular values below the numerical
rank ($s_i \le s_1 \max(n, m-1)\varepsilon$) are never used; a requested rank above it is capped.
Under `vmap` the rank may differ per trial (`energy`, `auto`): the reduced problem is then solved at
full size with the truncated directions zeroed, $\tilde A$ padded with a diagonal sentinel
$2\lVert\tilde A\rVert_F + 1$ (outside the spectrum of the kept block, so its eigenvectors separate
exactly), and the padded eigenpairs are set to NaN. With a fixed `rank` the reduced problem has that
size.

Execution on the CPU. jaxlib 0.10's LAPACK kernels split a batch over XLA's intra-op thread pool and
block until it is done; two such calls at once (two independent ones in one program, or one per
device of a sharded program) can hold every pool thread and wait for each other forever. The kernels
here therefore chain their LAPACK calls through data dependencies (`_after`), `dmd_batch` runs on one
device, and `dmd_sharded` runs an unbatched loop (`lax.map`) on each device.

References: Rowley, Mezić, Bagheri, Schlatter & Henningson, J. Fluid Mech. 641 (2009) 115-127;
Schmid, J. Fluid Mech. 656 (2010) 5-28; Tu, Rowley, Luchtenburg, Brunton & Kutz, J. Comput. Dyn. 1
(2014) 391-421; Gavish & Donoho, IEEE Trans. Inf. Theory 60 (2014) 5040-5053.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from hosejax.koopman.rank import energy_rank, numerical_rank, optimal_hard_threshold_rank

__all__ = [
    "KEPT_SPREAD_LIMIT",
    "METHODS",
    "DMDSettings",
    "dmd",
    "dmd_batch",
    "dmd_sharded",
    "frequencies",
    "mean_mode",
    "reconstruct",
    "warnings_for",
    "COMPANION_COND_LIMIT",
]

#: the DMD methods: the thesis's companion-matrix (Arnoldi) method, projected DMD, exact DMD
METHODS = ("companion", "svd", "exact")

_EPS = float(np.finfo(np.float64).eps)
#: `warnings_for` flags the companion method when cond(K)**2 * eps exceeds this (cond > ~6.7e4):
#: the normal equations (5.22) then lose more than 6 of the 16 digits
COMPANION_COND_LIMIT = 1e-6
#: `warnings_for` flags untruncated svd/exact DMD that keeps singular values below s_1 / this
KEPT_SPREAD_LIMIT = 1e8
_CNAN = complex(math.nan, math.nan)


@dataclasses.dataclass(frozen=True)
class DMDSettings:
    """How to decompose: static (hashable), so a change of settings recompiles.

    - `method`: one of `METHODS` (default `svd`);
    - at most one truncation: `rank` (a fixed rank >= 1), `energy` (the smallest rank whose singular
      values hold this fraction of $\\sum s_i^2$, $0 < e \\le 1$) or `auto` (Gavish-Donoho optimal hard
      threshold for unknown noise, `hosejax.koopman.rank`). None of them: full rank, i.e. the
      numerical rank of $X$ for svd/exact, and all $m-1$ Ritz values for companion (which is never
      truncated).
    """

    method: str = "svd"
    rank: int | None = None
    energy: float | None = None
    auto: bool = False

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(
                f"unknown DMD method {self.method!r}: choose one of {', '.join(METHODS)}"
            )
        if self.rank is not None:
            if isinstance(self.rank, bool) or not isinstance(self.rank, int | np.integer):
                raise ValueError(f"DMD rank must be a whole number >= 1, got {self.rank!r}")
            if self.rank < 1:
                raise ValueError(f"DMD rank must be a whole number >= 1, got {self.rank}")
            object.__setattr__(self, "rank", int(self.rank))
        if self.energy is not None:
            if isinstance(self.energy, bool) or not isinstance(
                self.energy, int | float | np.integer | np.floating
            ):
                raise ValueError(f"DMD energy must be a number in (0, 1], got {self.energy!r}")
            energy = float(self.energy)
            if not 0.0 < energy <= 1.0:
                raise ValueError(
                    f"DMD energy must be in (0, 1] (the fraction of sum(s**2) to keep), got {energy}"
                )
            object.__setattr__(self, "energy", energy)
        if not isinstance(self.auto, bool | np.bool_):
            raise ValueError(f"DMD auto must be True or False, got {self.auto!r}")
        object.__setattr__(self, "auto", bool(self.auto))
        given = [
            text
            for text, on in (
                (f"rank={self.rank}", self.rank is not None),
                (f"energy={self.energy}", self.energy is not None),
                ("auto=True", self.auto),
            )
            if on
        ]
        if len(given) > 1:
            raise ValueError(
                f"give at most one DMD truncation (rank, energy or auto), got {' and '.join(given)}"
            )
        if self.method == "companion" and given:
            raise ValueError(
                f"the companion method (5.13)-(5.22) is not truncated (got {given[0]}); "
                "use --method svd or exact to truncate"
            )

    @property
    def truncation(self) -> str:
        """The truncation in words, for messages and file attributes."""
        if self.rank is not None:
            return f"rank {self.rank}"
        if self.energy is not None:
            return f"energy {self.energy:g}"
        if self.auto:
            return "auto (Gavish-Donoho optimal hard threshold)"
        return "none (all Ritz values)" if self.method == "companion" else "none (numerical rank)"


# ----------------------------------------------------------------------------------------- kernels


def _powers(lam, count: int):
    """(r, count) matrix of lam_j**k, k = 0..count-1, by repeated multiplication (0**0 = 1)."""
    lam = jnp.asarray(lam)
    steps = jnp.broadcast_to(lam[:, None], (lam.shape[0], max(count - 1, 0)))
    ones = jnp.ones((lam.shape[0], 1), lam.dtype)
    return jnp.concatenate([ones, jnp.cumprod(steps, axis=1)], axis=1)[:, :count]


def _cond(s, q: int):
    """s_1/s_q of the n x q matrix X (inf when its q columns are linearly dependent, incl. n < q)."""
    if s.shape[0] < q:
        return jnp.asarray(jnp.inf)
    smin = s[q - 1]
    return jnp.where(smin > 0, s[0] / jnp.where(smin > 0, smin, 1.0), jnp.inf)


def _after(x, dep):
    """`x`, computed only once `dep` is: a true data dependency, ``x + 0 * (finite part of dep[0])``.

    Keeps two batched LAPACK calls from running at the same time. jaxlib 0.10's CPU LAPACK kernels
    split a batch over XLA's intra-op thread pool and block until it is done; two of them running
    concurrently (e.g. the orgqr that forms Q and the SVD of R, which do not depend on each other)
    can occupy every pool thread and wait for each other forever (observed on 2 cores). XLA drops
    optimization barriers before it schedules, so the order is enforced through the data.
    """
    d = jnp.ravel(dep)[0]
    d = jnp.real(d) if jnp.iscomplexobj(d) else d
    d = jnp.where(jnp.isfinite(d), d, 0.0).astype(jnp.real(x).dtype)
    return x + 0.0 * d


def _real_times(A, Z):
    """A @ Z for real A and complex Z as one real matmul (half the flops of a complex one)."""
    k = Z.shape[1]
    out = A @ jnp.concatenate([Z.real, Z.imag], axis=1)
    return jax.lax.complex(out[:, :k], out[:, k:])


def _companion(S):
    """The Arnoldi/companion-matrix method (5.13)-(5.22) with Vandermonde-scaled Ritz vectors."""
    n, m = S.shape
    q = m - 1
    K, last = S[:, :-1], S[:, -1]
    # (5.22): the normal equations, as in the thesis (they square cond(K); see warnings_for)
    c = jnp.linalg.solve(K.T @ K, K.T @ last)
    C = jnp.eye(q, k=-1, dtype=S.dtype).at[:, -1].set(c)  # (5.17)
    lam = jnp.linalg.eigvals(C)
    # V = K T^{-1} with the Vandermonde matrix T_jk = lam_j^k
    V = _real_times(K, jnp.linalg.solve(_powers(lam, q), jnp.eye(q, dtype=lam.dtype)))
    norms = jnp.linalg.norm(V, axis=0)
    s = jnp.linalg.svd(_after(K, V), compute_uv=False)  # after the solves (see _after)
    return dict(
        eigenvalues=lam,
        basis=None,
        coords=V,  # the modes, before normalisation
        amplitudes=norms.astype(lam.dtype),
        mode_norms=norms,
        valid=jnp.ones(q, bool),
        rank=jnp.asarray(q, jnp.int32),
        s=s,
        numerical_rank=numerical_rank(s, (n, q)),
    )


def _svd_dmd(S, settings: DMDSettings):
    """Projected (svd) or exact DMD on the QR-compressed snapshots, masked to a traced rank."""
    n, m = S.shape
    q = m - 1
    Q, R = jnp.linalg.qr(S)  # (n, p), (p, m), p = min(n, m)
    R = _after(R, Q)  # the SVD of R waits for the orgqr that forms Q (see _after)
    RX, RY = R[:, :-1], R[:, 1:]
    Ur, s, Vh = jnp.linalg.svd(RX, full_matrices=False)  # (p, k), (k,), (k, q), k = min(n, q)
    k = s.shape[0]
    nrank = numerical_rank(s, (n, q))
    if settings.rank is not None:
        r0 = min(settings.rank, k)
        wanted = jnp.asarray(r0, jnp.int32)
    elif settings.energy is not None:
        r0, wanted = k, energy_rank(s, settings.energy)
    elif settings.auto:
        r0, wanted = k, optimal_hard_threshold_rank(s, (n, q))
    else:
        r0, wanted = k, jnp.asarray(k, jnp.int32)
    rank = jnp.minimum(wanted, nrank)
    keep = jnp.arange(r0) < rank
    U = Ur[:, :r0] * keep[None, :]  # truncated directions zeroed
    sinv = jnp.where(keep, 1.0 / jnp.where(keep, s[:r0], 1.0), 0.0)
    VS = Vh[:r0].T * sinv[None, :]  # V_r S_r^{-1}
    Atilde = U.T @ (RY @ VS)
    sentinel = 2.0 * jnp.linalg.norm(Atilde) + 1.0
    Atilde = Atilde + jnp.diag(jnp.where(keep, 0.0, sentinel))
    lam, W = jnp.linalg.eig(Atilde)
    # the sentinel's eigenvectors are unit vectors on the truncated coordinates
    valid = jnp.sum(jnp.abs(W) ** 2 * keep[:, None], axis=0) > 0.5
    x0 = R[:, 0]  # x_0 in the basis Q
    if settings.method == "svd":
        # Phi = U_r W; U_r has orthonormal columns, so lstsq(Phi, x_0) = W^{-1} U_r^T x_0 (W here
        # still holds the sentinel's unit eigenvectors: invertible, and their coefficients are 0)
        Phi = _real_times(U, jnp.where(valid[None, :], W, 0.0))
        b = jnp.linalg.solve(W, (U.T @ x0).astype(W.dtype))
    else:
        Phi = _real_times(RY @ VS, jnp.where(valid[None, :], W, 0.0))
        b = jnp.linalg.lstsq(Phi, x0.astype(W.dtype))[0]  # as PyDMD: lstsq(modes, x_0)
    b = jnp.where(valid, b, 0.0)
    norms = jnp.linalg.norm(Phi, axis=0)  # = the norms of Q @ Phi
    amps = b * norms
    return dict(
        eigenvalues=lam,
        basis=Q,
        coords=Phi,  # modes = Q @ coords / norms
        amplitudes=amps,
        mode_norms=jnp.abs(amps),
        valid=valid,
        rank=rank,
        s=s,
        numerical_rank=nrank,
    )


def _pad(x, size: int, fill, axis: int = -1):
    extra = size - x.shape[axis]
    if extra == 0:
        return x
    widths = [(0, 0)] * x.ndim
    widths[axis] = (0, extra)
    return jnp.pad(x, widths, constant_values=fill)


def _order(norms, lam, valid):
    """Descending norms, padding last. Norms equal to ~12 digits (a conjugate pair of real data) put
    Im(lambda) > 0 first, so that rounding cannot swap a pair; other ties keep the eig order."""
    top = jnp.max(jnp.where(valid, norms, 0.0))
    scaled = jnp.where(valid, norms / jnp.where(top > 0, top, 1.0), -1.0)
    coarse = jnp.round(jnp.where(jnp.isfinite(scaled), scaled, -1.0) * 2.0**40)  # exact integers
    return jnp.argsort(2.0 * -coarse + (lam.imag <= 0), stable=True)


def _dmd(snapshots, settings: DMDSettings) -> dict:
    S = jnp.asarray(snapshots)
    if S.ndim != 2:
        raise ValueError(
            f"snapshots must be an (n, m) matrix (columns x_0..x_(m-1)), got {S.shape}"
        )
    if jnp.iscomplexobj(S):
        raise ValueError("snapshots must be real")
    n, m = S.shape
    if m < 2 or n < 1:
        raise ValueError(f"DMD needs at least 2 snapshots (columns) of size >= 1, got {S.shape}")
    S = S.astype(jnp.float64)
    q = m - 1
    raw = _companion(S) if settings.method == "companion" else _svd_dmd(S, settings)
    valid = raw["valid"]
    order = _order(raw["mode_norms"], raw["eigenvalues"], valid)
    valid = valid[order]
    # unit-norm modes in the sorted order (the norms of coords are those of the full-space modes)
    coords = raw["coords"][:, order]
    norms = jnp.linalg.norm(coords, axis=0)
    coords = coords * jnp.where(valid, 1.0 / jnp.where(valid, norms, 1.0), 0.0)[None, :]
    modes = coords if raw["basis"] is None else _real_times(raw["basis"], coords)

    def col(x):
        return jnp.where(valid, x[order], _CNAN)

    s = raw["s"]
    return {
        "eigenvalues": _pad(col(raw["eigenvalues"]), q, _CNAN),
        "modes": _pad(jnp.where(valid[None, :], modes, _CNAN), q, _CNAN),
        "amplitudes": _pad(col(raw["amplitudes"]), q, _CNAN),
        "mode_norms": _pad(jnp.where(valid, raw["mode_norms"][order], jnp.nan), q, jnp.nan),
        "rank": raw["rank"],
        "numerical_rank": raw["numerical_rank"],
        "cond": _cond(s, q),
        "singular_values": _pad(s, q, jnp.nan),
    }


@functools.partial(jax.jit, static_argnames=("settings",))
def dmd(snapshots, settings: DMDSettings = DMDSettings()) -> dict:  # noqa: B008 (frozen, hashable)
    r"""DMD of one trial (jitted; `settings` is static).

    `snapshots`: (n, m) real, columns $x_0, \dots, x_{m-1}$ in time order, $m \ge 2$. Returns arrays of
    the fixed length $r_{\max} = m-1$, NaN beyond `rank`, sorted by descending `mode_norms`:

    - `eigenvalues` (r_max,) complex128: $\lambda_j$ (Ritz values for companion);
    - `modes` (n, r_max) complex128: unit-norm modes;
    - `amplitudes` (r_max,) complex128: $x_k \approx \sum_j$ amplitudes_j $\lambda_j^k$ modes_j;
    - `mode_norms` (r_max,) float64: |amplitudes| ($\lVert v_j\rVert$ for companion,
      $|b_j|\lVert\phi_j\rVert$ for svd/exact);
    - `rank` () int32: the number of eigenvalues (m-1 for companion; for svd/exact the truncation rank,
      capped by the numerical rank);
    - `numerical_rank` () int32: the number of singular values of $X$ above
      $s_1\max(n, m-1)\varepsilon$;
    - `cond` () float64: the 2-norm condition number $s_1/s_{m-1}$ of $X = \mathcal K =$
      snapshots[:, :-1] as a basis of its $m-1$ columns (inf when they are linearly dependent, in
      particular when n < m-1); the normal equations (5.22) have condition number cond**2;
    - `singular_values` (r_max,) float64: those of $X$, descending (NaN beyond min(n, m-1)).
    """
    return _dmd(snapshots, settings)


@functools.partial(jax.jit, static_argnames=("settings",))
def dmd_batch(snapshots, settings: DMDSettings = DMDSettings()) -> dict:  # noqa: B008
    """`dmd` over a batch of trials: (trials, n, m) -> the same keys with a leading trials axis.

    `jax.jit(jax.vmap(dmd))` with `settings` static: one compile per (shape, settings). Runs on one
    device (on the CPU, jaxlib's batched LAPACK calls spread the trials over the intra-op threads);
    `dmd_sharded` splits the trials over devices instead. Same results as `dmd` per trial, to
    rounding (batched matmuls may sum in another order).
    """
    if jnp.ndim(snapshots) != 3:
        raise ValueError(f"snapshots must be (trials, n, m), got {jnp.shape(snapshots)}")
    return jax.vmap(lambda s: _dmd(s, settings))(snapshots)


@functools.lru_cache(maxsize=32)
def _sharded_kernel(settings: DMDSettings, devices: tuple):
    from jax.sharding import PartitionSpec

    from hosejax import devices as hdev

    mesh = hdev.batch_mesh(devices)
    # per device a sequential loop (lax.map), not vmap: batched LAPACK calls on several devices at
    # once deadlock jaxlib 0.10's CPU thread pool (see _after); unbatched ones run inline
    per_device = jax.shard_map(
        lambda x: jax.lax.map(lambda s: _dmd(s, settings), x),
        mesh=mesh,
        in_specs=PartitionSpec("batch"),
        out_specs=PartitionSpec("batch"),
        check_vma=False,
    )
    batch = hdev.batch_sharding(mesh)
    return jax.jit(per_device, in_shardings=batch, out_shardings=batch), batch


def dmd_sharded(snapshots, settings: DMDSettings = DMDSettings(), devices=None) -> dict:  # noqa: B008
    """`dmd_batch` with the trials split over `devices` (default: all local devices) by `shard_map`.

    On the CPU a vmapped batch runs on one core; hosejax asks JAX for one CPU device per core
    (`hosejax.devices`). The batch is padded to a multiple of the device count with copies of its last
    trial (dropped from the result). Same results as `dmd_batch`.
    """
    devices = tuple(jax.local_devices() if devices is None else devices)
    x = np.asarray(snapshots)
    if x.ndim != 3:
        raise ValueError(f"snapshots must be (trials, n, m), got {x.shape}")
    trials = x.shape[0]
    size = -(-trials // len(devices)) * len(devices)
    if size != trials:
        x = np.concatenate([x, np.repeat(x[-1:], size - trials, axis=0)])
    fn, sharding = _sharded_kernel(settings, devices)
    out = fn(jax.device_put(x, sharding))
    return out if size == trials else _first(out, trials)


@functools.partial(jax.jit, static_argnums=1)
def _first(tree, count: int):
    return jax.tree.map(lambda a: a[:count], tree)


# ----------------------------------------------------------------------------------------- helpers


def frequencies(eigenvalues, dt) -> dict:
    r"""Continuous-time rates of DMD eigenvalues sampled every `dt` (s), with $\log$ the principal branch.

    - `omega` = $\mathrm{Im}\log\lambda/\Delta t$ (5.26), rad/s, in $(-\pi/\Delta t, \pi/\Delta t]$;
    - `hz` = omega/(2 pi), Hz (PyDMD's `.frequency`); the Nyquist frequency is $1/(2\Delta t)$;
    - `growth` = $\mathrm{Re}\log\lambda/\Delta t = \log|\lambda|/\Delta t$, 1/s (PyDMD's
      `.growth_rate` is $\mathrm{Re}\,\lambda/\Delta t$, a different quantity).

    So $\lambda = e^{(g + i\omega)\Delta t}$. NaN (padding) stays NaN. Works on any shape.
    """
    if isinstance(dt, int | float) and not dt > 0:
        raise ValueError(f"the sampling interval dt must be > 0, got {dt}")
    return _frequencies(jnp.asarray(eigenvalues, jnp.complex128), dt)


@jax.jit
def _frequencies(eigenvalues, dt):
    log = jnp.log(eigenvalues)
    omega = log.imag / dt
    return {"omega": omega, "hz": omega / (2 * jnp.pi), "growth": log.real / dt}


def mean_mode(eigenvalues):
    """Index (along the last axis) of the eigenvalue closest to 1: the time-averaged mean (§5.5.2).

    NaN padding is ignored; for a batch (trials, r) it returns one index per trial.
    """
    return _mean_mode(jnp.asarray(eigenvalues))


@jax.jit
def _mean_mode(lam):
    distance = jnp.where(jnp.isnan(lam), jnp.inf, jnp.abs(lam - 1.0))
    return jnp.argmin(distance, axis=-1)


@functools.partial(jax.jit, static_argnames=("m",))
def _reconstruct(eigenvalues, modes, amplitudes, m: int):
    valid = ~jnp.isnan(eigenvalues)
    lam = jnp.where(valid, eigenvalues, 0.0)
    amp = jnp.where(valid, amplitudes, 0.0)
    phi = jnp.where(valid[None, :], modes, 0.0)
    return phi @ (amp[:, None] * _powers(lam, m))


def reconstruct(result: dict, m: int):
    r"""$x_k = \sum_j b_j \phi_j \lambda_j^k$, $k = 0..m-1$: (n, m) complex, or (trials, n, m) for a batch.

    Uses `amplitudes` and unit `modes` of a `dmd`/`dmd_batch` result (any method), skipping NaN padding.
    `m` may exceed the number of snapshots (prediction).
    """
    lam, modes, amps = result["eigenvalues"], result["modes"], result["amplitudes"]
    if jnp.ndim(lam) == 2:
        return jax.vmap(_reconstruct, in_axes=(0, 0, 0, None))(lam, modes, amps, m)
    return _reconstruct(lam, modes, amps, m)


def warnings_for(
    result: dict,
    dt: float,
    settings: DMDSettings | None = None,
    *,
    labels: Sequence[str] | None = None,
    nyquist_margin: float = 0.05,
    nyquist_share: float = 0.05,
) -> list[str]:
    """Host-side checks of a `dmd` (one trial) or `dmd_batch` result; one message per problem found.

    Each message names the trial (`labels[i]`, default "trial i", or "the snapshots" for one trial),
    the problem and the fix:
    - a mode within `nyquist_margin` (5%) of the Nyquist frequency pi/dt rad/s = 1/(2 dt) Hz, of norm at
      least `nyquist_share` (5%) of the largest mode other than the mean (noise modes fill the band) (aliased
      or undersampled: sample faster);
    - the companion method on an ill-conditioned snapshot matrix: (5.22) squares cond, so when
      cond**2 * eps > 1e-6 (cond > ~6.7e4, `COMPANION_COND_LIMIT`) or the columns are dependent its
      Ritz values are unreliable (use --method svd --rank auto); `settings` must say the method;
    - nearly rank-deficient data for untruncated svd/exact (it keeps singular values below
      s_1/1e8, `KEPT_SPREAD_LIMIT`, and divides by them), or a fixed rank above the numerical rank
      (capped);
    - non-finite eigenvalues (NaN/inf in the data, or a singular solve).
    """
    if not dt > 0:
        raise ValueError(f"the sampling interval dt must be > 0, got {dt}")
    r = {k: np.asarray(v) for k, v in result.items()}
    single = r["eigenvalues"].ndim == 1
    if single:
        r = {k: v[None] for k, v in r.items()}
    trials, rmax = r["eigenvalues"].shape
    if labels is None:
        labels = ["the snapshots"] if single else [f"trial {i}" for i in range(trials)]
    elif len(labels) != trials:
        raise ValueError(f"{len(labels)} labels for {trials} trials")
    method = settings.method if settings is not None else None
    untruncated = settings is not None and (
        settings.rank is None and settings.energy is None and not settings.auto
    )
    nyquist_hz = 1.0 / (2.0 * dt)
    out = []
    for i, name in enumerate(labels):
        rank = int(r["rank"][i])
        nrank = int(r["numerical_rank"][i])
        cond = float(r["cond"][i])
        lam = r["eigenvalues"][i, :rank]
        norms = r["mode_norms"][i, :rank]
        if rank == 0:
            out.append(
                f"{name}: the snapshot matrix is zero (numerical rank 0): DMD found no modes; "
                "check the input data"
            )
            continue
        if not np.all(np.isfinite(lam)):
            bad = int(np.sum(~np.isfinite(lam)))
            fix = (
                "the companion normal equations (5.22) are singular: use --method svd --rank auto"
                if method == "companion"
                else "check the snapshots for NaN/inf"
            )
            out.append(f"{name}: {bad} of {rank} eigenvalues are not finite; {fix}")
        if method == "companion" and (
            not math.isfinite(cond) or cond**2 * _EPS > COMPANION_COND_LIMIT
        ):
            if math.isfinite(cond):
                detail = (
                    f"cond(K) = {cond:.2g}, so the normal equations (5.22) have condition number "
                    f"cond**2 = {cond**2:.2g} and lose ~{min(16, math.log10(cond**2)):.0f} of 16 digits"
                )
            else:
                detail = "its columns are linearly dependent (cond(K) = inf), so (5.22) is singular"
            out.append(
                f"{name}: the snapshot matrix K (numerical rank {nrank} of {rmax} columns) is too "
                f"ill-conditioned for the companion method: {detail}; its Ritz values and modes are "
                "not reliable. Use --method svd --rank auto (SVD-based DMD with the optimal hard "
                "threshold)"
            )
        if method in ("svd", "exact"):
            if settings.rank is not None and nrank < settings.rank:
                out.append(
                    f"{name}: rank {settings.rank} was requested but the snapshot matrix has "
                    f"numerical rank {nrank}: DMD used rank {rank}; ask for --rank {max(nrank, 1)} "
                    "or less (or --rank auto)"
                )
            elif untruncated and rank > 0:
                s = r["singular_values"][i]
                spread = float(s[0] / s[rank - 1]) if s[rank - 1] > 0 else math.inf
                if spread > KEPT_SPREAD_LIMIT:
                    out.append(
                        f"{name}: the snapshot matrix is nearly rank-deficient (numerical rank "
                        f"{nrank} of {rmax} columns): the untruncated DMD kept all {rank} "
                        f"directions above rounding, down to s_{rank}/s_1 = {1 / spread:.1e}, and "
                        "divides by those singular values, so its smallest modes are amplified "
                        "noise; truncate with --rank auto (or --rank N / --energy E)"
                    )
        finite = np.isfinite(lam)
        hz = np.abs(np.angle(lam[finite])) / (2.0 * np.pi * dt)
        # only modes that matter: at least `nyquist_share` of the largest mode other than the mean
        # (noise fills the whole band, Nyquist included, with tiny modes)
        fn = norms[finite]
        others = np.abs(lam[finite] - 1.0) > 1e-6
        scale = np.max(fn[others]) if np.any(others) else np.max(fn, initial=0.0)
        near = (hz >= (1.0 - nyquist_margin) * nyquist_hz) & (fn >= nyquist_share * scale)
        if np.any(near):
            j = int(np.argmax(np.where(near, norms[finite], -np.inf)))
            out.append(
                f"{name}: {int(near.sum())} mode(s) within {nyquist_margin:.0%} of the Nyquist "
                f"frequency {nyquist_hz:.4g} Hz (pi/dt = {np.pi / dt:.4g} rad/s for dt = {dt:g} s), "
                f"the largest at {hz[j]:.4g} Hz (|lambda| = {abs(lam[finite][j]):.3g}, mode norm "
                f"{norms[finite][j]:.3g}): it may be aliased from a faster motion; sample faster "
                "(smaller dt) to resolve it"
            )
    return out
