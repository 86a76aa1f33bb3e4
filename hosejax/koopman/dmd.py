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

The result is a `DMDResult` (`hosejax.koopman.results`): a pytree with PyDMD's names (`eigs`, `modes`,
`amplitudes`, `frequency`), the continuous-time rates $\omega_j = \log\lambda_j/\Delta t$,
`frequency` $= \mathrm{Im}\,\omega_j/2\pi$ and `growth_rate` $= \mathrm{Re}\,\omega_j$ for the kernels'
optional `dt` (default 1: per sample), and still readable by the keys of the dict it used to be
(`result["eigenvalues"]`, `result["mode_norms"]`, `dict(result)`).

Conventions of the result (the same for the three methods):
- `modes[:, j]` has unit 2-norm; `amplitudes[j]` carries the scale, so $x_k \approx
  \sum_j$ `amplitudes[j] * eigenvalues[j]**k * modes[:, j]` (`reconstruct`). For companion the modes are
  $v_j/\lVert v_j\rVert$ and the amplitudes $\lVert v_j\rVert$ (real, positive); for svd/exact the modes
  are $\phi_j/\lVert\phi_j\rVert$ and the amplitudes $b_j\lVert\phi_j\rVert$.
- `mode_norms[j] = |amplitudes[j]|`: $\lVert v_j\rVert$ (companion), $|b_j|\,\lVert\phi_j\rVert$
  (svd/exact), the size of mode $j$ in $x_0$.
- everything has the fixed length $r_{\max} = m-1$ (so trials of one shape vmap together); entries
  beyond `rank` are NaN; modes are sorted by descending `mode_norms`.

Numerics. svd-DMD first tries the method of snapshots (Sirovich 1987): the Gram matrix
$G = S^TS$ ($m \times m$; 2m^2n flops against 4nm^2 for a QR of S and forming Q) holds every
product the method needs, $X^TX = G_{:q,:q}$, $X^TY = G_{:q,1:}$ and $X^Tx_0 = G_{:q,0}$ ($q = m-1$).
The symmetric eigensolve $X^TX = V\,\mathrm{diag}(\mu)\,V^T$ gives $s_i = \sqrt{\mu_i}$ and $V$;
with $P = V_rS_r^{-1}$, $\tilde A = P^T(X^TY)P$, $\tilde AW = W\Lambda$, the modes are
$\Phi = U_rW = X(PW)$ (one $n \times q$ by $q \times r$ product) and $b = W^{-1}P^TX^Tx_0$. Forming $G$
squares the condition number: $\mu_i$ is computed with an absolute error of about
$m\varepsilon\mu_{\max}$, so $s_i$ keeps about $16 - 2\log_{10}(s_1/s_i)$ digits (the SVD keeps
$16 - \log_{10}(s_1/s_i)$), and the eigenvalues and modes lose about a factor $\mathrm{cond}(X)$
more than through the SVD. A trial therefore takes this path only when
$\mu_{\min} \ge$ `GRAM_MIN_RATIO` $\mu_{\max} = 10^{-6}\mu_{\max}$, i.e. $\mathrm{cond}(X) \le 10^3$:
then every singular value, the numerical rank (all $q$: $s_q \ge 10^{-3}s_1$), `cond` and any
truncation are decided from eigenvalues at least $10^{-6}\mu_{\max} \gg m\varepsilon\mu_{\max}$ (at
most ~3 of the 16 digits lost over the SVD path). Every other trial (nearly rank-deficient, $n < q$,
NaN/inf) goes through the QR path below. The norms that scale the modes are those of the computed
vectors $X(PW)$, not $c^TGc$.

The QR path (always for exact DMD): compress the snapshots with a thin QR, $[x_0 \dots x_{m-1}] = QR$
(so $X = QR_X$, $Y = QR_Y$ with $R_X = R[:, :-1]$, $R_Y = R[:, 1:]$), and work with the small $R$: the
SVD of $X$ is $Q\,\mathrm{svd}(R_X)$, $\tilde A = U_R^T R_Y V_r S_r^{-1}$, $\Phi = Q\Phi_R$ and
$\Phi^+x_0 = \Phi_R^+ R[:, 0]$ ($Q$ has orthonormal columns). This is backward stable and gives the
same numbers as the textbook formulas to rounding. Directions with singular values below the numerical
rank ($s_i \le s_1 \max(n, m-1)\varepsilon$) are never used; a requested rank above it is capped.
Under `vmap` the rank may differ per trial (`energy`, `auto`): the reduced problem is then solved at
full size with the truncated directions zeroed, $\tilde A$ padded with a diagonal sentinel
$2\lVert\tilde A\rVert_F + 1$ (outside the spectrum of the kept block, so its eigenvectors separate
exactly), and the padded eigenpairs are set to NaN. With a fixed `rank` the reduced problem has that
size. Modes and amplitudes are each determined up to a common phase (eigenvectors are); their
product, and everything else, is what two paths or two runs agree on to rounding.

Execution on the CPU. `dmd` (and `dmd_sharded`, a loop of it) decides per trial with `lax.cond`;
under `vmap` both paths run and the result is selected. `dmd_batch` on concrete arrays runs the
method of snapshots as three stages: the Gram matrices and the modes as numpy (BLAS) matrix
products split over the cores (XLA's CPU batched matrix products ran 3-5x slower than numpy's for
these shapes, measured), the eigensolves and reduced problems in one `jit(vmap)` program, and the
rejected trials through the QR path. jaxlib 0.10's LAPACK kernels split a batch over XLA's
intra-op thread pool and block until it is done; two such calls at once (two independent ones in
one program, or one per device of a sharded program) can hold every pool thread and wait for each
other forever. The kernels here therefore chain their LAPACK calls through data dependencies
(`_after`), batched LAPACK runs on one device, and `dmd_sharded` runs an unbatched loop (`lax.map`)
on each device.

What reads a result (`frequencies`, `mean_mode`, `reconstruct`, `warnings_for`) is in
`hosejax.koopman.results`.

References: Rowley, Mezić, Bagheri, Schlatter & Henningson, J. Fluid Mech. 641 (2009) 115-127;
Schmid, J. Fluid Mech. 656 (2010) 5-28; Sirovich, Q. Appl. Math. 45 (1987) 561-571; Tu, Rowley,
Luchtenburg, Brunton & Kutz, J. Comput. Dyn. 1 (2014) 391-421; Gavish & Donoho, IEEE Trans. Inf.
Theory 60 (2014) 5040-5053.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from hosejax.koopman.rank import energy_rank, numerical_rank, optimal_hard_threshold_rank
from hosejax.koopman.results import DMDResult

__all__ = [
    "METHODS",
    "DMDResult",
    "DMDSettings",
    "dmd",
    "dmd_batch",
    "dmd_sharded",
]

#: the DMD methods: the thesis's companion-matrix (Arnoldi) method, projected DMD, exact DMD
METHODS = ("companion", "svd", "exact")
_CNAN = complex(math.nan, math.nan)
#: the method of snapshots (svd) is used for a trial when the eigenvalues of its Gram matrix X^T X
#: (the squared singular values of X) satisfy mu_min >= GRAM_MIN_RATIO * mu_max, i.e. cond(X) <= 1e3;
#: other trials go through the QR path (module docstring, "Numerics")
GRAM_MIN_RATIO = 1e-6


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


def one_blas_thread():
    """A context in which the BLAS/LAPACK libraries loaded in this process use one thread each.

    jaxlib's CPU LAPACK kernels (QR, SVD, eigensolves of the DMD) take their routines from scipy's
    OpenBLAS and split a batch of trials over XLA's intra-op threads, one matrix per call; the host
    matrix products of `dmd_batch` split the trials over one thread per core. With OpenBLAS's own
    threads on as well, every small call wakes its threads and the 2 x 2 threads fight over the
    cores: measured on 512 trials of (600, 69) on 2 cores, the batched QR ran 26 times slower (22
    instead of 580 QRs/s), and `hosejax koopman` on 4096 trials took minutes instead of seconds
    (threadpoolctl sets the limit).
    """
    import scipy.linalg  # noqa: F401 (loads the OpenBLAS jaxlib's LAPACK kernels use, to limit it too)
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")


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
    s = jnp.linalg.svd(_after(K, V), compute_uv=False)  # after the solves (see _after)
    return dict(
        eigenvalues=lam,
        coords=V,  # the modes, before normalisation; amplitude = norm (b = 1)
        b=jnp.ones(q, lam.dtype),
        valid=jnp.ones(q, bool),
        rank=jnp.asarray(q, jnp.int32),
        s=s,
        numerical_rank=numerical_rank(s, (n, q)),
    )


def _truncation(s, shape, settings: DMDSettings):
    r"""(r0, rank, keep): the static size r0 of the reduced problem, the traced rank (capped by the
    numerical rank) and the mask of the kept directions, from the singular values `s` of the
    $n \times q$ matrix X (`shape` = (n, q)); also the numerical rank."""
    k = s.shape[0]
    nrank = numerical_rank(s, shape)
    if settings.rank is not None:
        r0 = min(settings.rank, k)
        wanted = jnp.asarray(r0, jnp.int32)
    elif settings.energy is not None:
        r0, wanted = k, energy_rank(s, settings.energy)
    elif settings.auto:
        r0, wanted = k, optimal_hard_threshold_rank(s, shape)
    else:
        r0, wanted = k, jnp.asarray(k, jnp.int32)
    rank = jnp.minimum(wanted, nrank)
    keep = jnp.arange(r0) < rank
    return r0, rank, keep, nrank


def _reduced_eig(Atilde, keep):
    r"""Eigenpairs of the reduced operator with the truncated directions parked on a sentinel
    $2\lVert\tilde A\rVert_F + 1$ (see the module docstring), and which of them are kept."""
    sentinel = 2.0 * jnp.linalg.norm(Atilde) + 1.0
    Atilde = Atilde + jnp.diag(jnp.where(keep, 0.0, sentinel))
    lam, W = jnp.linalg.eig(Atilde)
    # the sentinel's eigenvectors are unit vectors on the truncated coordinates
    valid = jnp.sum(jnp.abs(W) ** 2 * keep[:, None], axis=0) > 0.5
    return lam, W, valid


def _svd_dmd(S, settings: DMDSettings):
    """Projected (svd) or exact DMD on the QR-compressed snapshots, masked to a traced rank.

    Returns the unnormalised modes in the full space (`coords`, n x r0: Q times the modes of R) and
    their amplitudes `b` (x_0 ~ coords @ b)."""
    n, m = S.shape
    q = m - 1
    Q, R = jnp.linalg.qr(S)  # (n, p), (p, m), p = min(n, m)
    R = _after(R, Q)  # the SVD of R waits for the orgqr that forms Q (see _after)
    RX, RY = R[:, :-1], R[:, 1:]
    Ur, s, Vh = jnp.linalg.svd(RX, full_matrices=False)  # (p, k), (k,), (k, q), k = min(n, q)
    r0, rank, keep, nrank = _truncation(s, (n, q), settings)
    U = Ur[:, :r0] * keep[None, :]  # truncated directions zeroed
    sinv = jnp.where(keep, 1.0 / jnp.where(keep, s[:r0], 1.0), 0.0)
    VS = Vh[:r0].T * sinv[None, :]  # V_r S_r^{-1}
    lam, W, valid = _reduced_eig(U.T @ (RY @ VS), keep)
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
    return dict(
        eigenvalues=lam,
        coords=_real_times(Q, Phi),  # the modes in the full space
        b=b,
        valid=valid,
        rank=rank,
        s=s,
        numerical_rank=nrank,
    )


def _gram_svd(G, n: int, settings: DMDSettings):
    r"""Projected DMD from the Gram matrix $G = S^TS$ of the snapshots (the method of snapshots).

    $X^TX = G_{:q,:q} = V\Sigma^2V^T$ (a symmetric eigensolve), $X^TY = G_{:q,1:}$, $X^Tx_0 = G_{:q,0}$;
    with $P = V_r\Sigma_r^{-1}$: $\tilde A = P^T(X^TY)P$, $\tilde AW = W\Lambda$, modes
    $\Phi = U_rW = X(PW)$ and $b = W^{-1}U_r^Tx_0 = W^{-1}P^TX^Tx_0$. Returns `C` $= PW$ (q x r0, so
    that $\Phi = XC$), `b`, the eigenvalues, ranks, singular values $\sqrt{\mu_i}$ and `ok`: whether
    $\mu_{\min} \ge$ `GRAM_MIN_RATIO` $\mu_{\max}$ (else the QR path must be used)."""
    m = G.shape[0]
    q = m - 1
    mu, V = jnp.linalg.eigh(G[:q, :q])  # ascending (symmetrised input)
    mu, V = mu[::-1], V[:, ::-1]
    ok = jnp.all(jnp.isfinite(mu)) & (mu[-1] > 0) & (mu[-1] >= GRAM_MIN_RATIO * mu[0])
    s = jnp.sqrt(jnp.maximum(mu, 0.0))
    r0, rank, keep, nrank = _truncation(s, (n, q), settings)
    sinv = jnp.where(keep, 1.0 / jnp.where(keep, s[:r0], 1.0), 0.0)
    P = V[:, :r0] * sinv[None, :]  # V_r S_r^{-1}, truncated directions zeroed
    lam, W, valid = _reduced_eig(P.T @ (G[:q, 1:] @ P), keep)
    b = jnp.linalg.solve(W, (P.T @ G[:q, 0]).astype(W.dtype))
    b = jnp.where(valid, b, 0.0)
    C = _real_times(P, jnp.where(valid[None, :], W, 0.0))
    return dict(eigenvalues=lam, C=C, b=b, valid=valid, rank=rank, s=s, numerical_rank=nrank, ok=ok)


def _pad(x, size: int, fill, axis: int = -1):
    extra = size - x.shape[axis]
    if extra == 0:
        return x
    widths = [(0, 0)] * x.ndim
    widths[axis] = (0, extra)
    return jnp.pad(x, widths, constant_values=fill)


def _order(norms, lam, valid):
    """Descending norms, padding last. The two members of a conjugate pair (eigenvalues exactly
    conjugate, as LAPACK returns them for a real matrix) are ranked by the larger of their two norms
    and Im(lambda) > 0 first, so that rounding cannot swap or separate a pair; other norms equal to
    ~12 digits keep the eig order."""
    pair = (lam[:, None] == jnp.conj(lam)[None, :]) & (lam.imag != 0)[:, None] & valid[None, :]
    norms = jnp.maximum(norms, jnp.max(jnp.where(pair, norms[None, :], -jnp.inf), axis=1))
    top = jnp.max(jnp.where(valid, norms, 0.0))
    scaled = jnp.where(valid, norms / jnp.where(top > 0, top, 1.0), -1.0)
    coarse = jnp.round(jnp.where(jnp.isfinite(scaled), scaled, -1.0) * 2.0**40)  # exact integers
    return jnp.argsort(2.0 * -coarse + (lam.imag <= 0), stable=True)


def _finish(raw, norms, q: int, width: int, dt):
    """The result's fields from the raw eigenpairs and the norms of the unnormalised modes: sorted
    by descending mode norm, NaN past the rank, per-mode fields of length `width`; also `order` and
    `scale` (sorted column j of the modes is column order[j] times scale[j]: 1/norm, NaN past the
    rank). `modes` is left empty (the callers fill it)."""
    valid = raw["valid"]
    amps = raw["b"] * norms
    mode_norms = jnp.abs(amps)
    order = _order(mode_norms, raw["eigenvalues"], valid)[:width]
    ok = valid[order]

    def col(x, fill):
        return _pad(jnp.where(ok, x[order], fill), width, fill)

    scale = col(1.0 / jnp.where(valid, norms, 1.0), jnp.nan)
    s = raw["s"]
    result = DMDResult.from_eigs(
        dt,
        eigs=col(raw["eigenvalues"], _CNAN),
        modes=jnp.zeros((0,)),
        amplitudes=col(amps, _CNAN),
        mode_norm=col(mode_norms, jnp.nan),
        rank=raw["rank"],
        numerical_rank=raw["numerical_rank"],
        cond=_cond(s, q),
        singular_values=_pad(s, q, jnp.nan),
    )
    return result, _pad(order, width, 0), scale


def _check(S):
    if S.ndim != 2:
        raise ValueError(
            f"snapshots must be an (n, m) matrix (columns x_0..x_(m-1)), got {S.shape}"
        )
    if jnp.iscomplexobj(S):
        raise ValueError("snapshots must be real")
    n, m = S.shape
    if m < 2 or n < 1:
        raise ValueError(f"DMD needs at least 2 snapshots (columns) of size >= 1, got {S.shape}")


def _uses_gram(settings: DMDSettings, n: int, q: int) -> bool:
    """Whether the method of snapshots is tried (svd with at least as many rows as columns of X)."""
    return settings.method == "svd" and n >= q


def _dmd(snapshots, settings: DMDSettings, dt=1.0, path: str = "auto") -> DMDResult:
    """One trial; `path` "auto" tries the method of snapshots (svd) and falls back to QR, "qr" never
    tries it."""
    S = jnp.asarray(snapshots)
    _check(S)
    S = S.astype(jnp.float64)
    n, m = S.shape
    q = m - 1
    if settings.method == "companion":
        raw = _companion(S)
    elif path == "auto" and _uses_gram(settings, n, q):
        g = _gram_svd(S.T @ S, n, settings)

        def gram(_):
            keys = ("eigenvalues", "b", "valid", "rank", "s", "numerical_rank")
            return dict({k: g[k] for k in keys}, coords=_real_times(S[:, :-1], g["C"]))

        def qr(_):  # after the Gram path's last LAPACK call, under vmap too (see _after)
            return _svd_dmd(_after(S, g["b"]), settings)

        raw = jax.lax.cond(g["ok"], gram, qr, None)
    else:
        raw = _svd_dmd(S, settings)
    coords = raw["coords"]
    norms = jnp.linalg.norm(coords, axis=0)
    result, order, scale = _finish(raw, norms, q, q, dt)
    modes = coords[:, order] * scale[None, :]
    return dataclasses.replace(result, modes=modes)


@functools.partial(jax.jit, static_argnames=("settings",))
def dmd(snapshots, settings: DMDSettings = DMDSettings(), dt=1.0) -> DMDResult:  # noqa: B008 (frozen, hashable)
    r"""DMD of one trial (jitted; `settings` is static, `dt` is traced: a new `dt` does not recompile).

    `snapshots`: (n, m) real, columns $x_0, \dots, x_{m-1}$ in time order, $m \ge 2$, taken `dt`
    apart (seconds; default 1, i.e. rates per sample: the snapshots alone do not say it). Returns a
    `DMDResult` (a pytree; see its docstring for the maths of the rates) of arrays of the fixed length
    $r_{\max} = m-1$, NaN beyond `rank`, sorted by descending `mode_norm`; the old dict keys still
    read it (`result["eigenvalues"]` is `result.eigs`, `result["mode_norms"]` is `result.mode_norm`):

    - `eigs` (`"eigenvalues"`) (r_max,) complex128: $\lambda_j$ (Ritz values for companion);
    - `modes` (n, r_max) complex128: unit-norm modes;
    - `amplitudes` (r_max,) complex128: $x_k \approx \sum_j$ amplitudes_j $\lambda_j^k$ modes_j;
    - `mode_norm` (`"mode_norms"`) (r_max,) float64: |amplitudes| ($\lVert v_j\rVert$ for companion,
      $|b_j|\lVert\phi_j\rVert$ for svd/exact);
    - `rank` () int32: the number of eigenvalues (m-1 for companion; for svd/exact the truncation rank,
      capped by the numerical rank);
    - `numerical_rank` () int32: the number of singular values of $X$ above
      $s_1\max(n, m-1)\varepsilon$;
    - `cond` () float64: the 2-norm condition number $s_1/s_{m-1}$ of $X = \mathcal K =$
      snapshots[:, :-1] as a basis of its $m-1$ columns (inf when they are linearly dependent, in
      particular when n < m-1); the normal equations (5.22) have condition number cond**2;
    - `singular_values` (r_max,) float64: those of $X$, descending (NaN beyond min(n, m-1));
    - `dt` () float64, `omega` (r_max,) complex128 $= \log\lambda_j/\Delta t$, `frequency`
      (r_max,) float64 $= \arg\lambda_j/(2\pi\Delta t)$ Hz, `growth_rate` (r_max,) float64
      $= \log|\lambda_j|/\Delta t$ 1/s.
    """
    return _dmd(snapshots, settings, dt)


#: the modes' columns `dmd_batch` returns: all r_max = m-1 (NaN past each rank), or as many as the
#: largest rank in the batch
MODE_COLUMNS = ("all", "rank")


def dmd_batch(
    snapshots,
    settings: DMDSettings = DMDSettings(),  # noqa: B008 (frozen, hashable)
    dt=1.0,
    *,
    time_axis: int = -1,
    mode_columns: str = "all",
) -> DMDResult:
    """`dmd` over a batch of trials: (trials, n, m) -> a `DMDResult` with a leading trials axis.

    - `dt`: one sampling interval for all trials, or one per trial (shape (trials,)); default 1.
    - `time_axis`: -1 (default) when the snapshots are the columns, (trials, n, m); -2 when they are
      the rows, (trials, m, n) (a camera file's (frame, 3N) layout: no transposed copy is made). The
      modes' rows follow the snapshots' rows either way, (trials, n, columns).
    - `mode_columns`: "all" (default): the per-mode fields have the fixed length r_max = m-1, NaN
      past each trial's rank, as `dmd`; "rank": they have as many columns as the largest `rank` in
      the batch (at least 1), the rest of each trial NaN as before (a fixed `rank` r: r columns,
      where "all" stores m-1).

    Same results as `dmd` per trial, to rounding. On concrete arrays, svd-DMD runs the method of
    snapshots batched (module docstring, "Numerics"): the Gram matrices $S^TS$ and the modes
    $X(PW)$ as BLAS matrix products on the host, split over the cores, one BLAS thread each; the
    symmetric eigensolves and the small reduced problems in one `jit(vmap)` XLA program; then the
    trials the Gram test rejects again through the QR path (`jit(vmap)`, batches padded to a power
    of two, so at most log2(trials) + 1 compiles per shape and settings). Inside a JAX transform
    (traced snapshots or `dt`), and for the companion and exact methods, it is `jit(vmap(dmd))`:
    one compile per (shape, settings), run on one device (jaxlib's batched LAPACK calls spread the
    trials over XLA's intra-op threads); `dmd_sharded` splits the trials over devices instead.
    """
    if jnp.ndim(snapshots) != 3:
        raise ValueError(f"snapshots must be (trials, n, m), got {jnp.shape(snapshots)}")
    if time_axis not in (-1, -2, 1, 2):
        raise ValueError(f"time_axis must be -1 (columns) or -2 (rows), got {time_axis!r}")
    if mode_columns not in MODE_COLUMNS:
        raise ValueError(f"mode_columns must be one of {MODE_COLUMNS}, got {mode_columns!r}")
    rows = time_axis in (-2, 1)
    traced = isinstance(snapshots, jax.core.Tracer) or isinstance(dt, jax.core.Tracer)
    trials = jnp.shape(snapshots)[0]
    n, m = jnp.shape(snapshots)[1:][::-1] if rows else jnp.shape(snapshots)[1:]
    if traced or not _uses_gram(settings, n, m - 1):
        out = _vmapped(snapshots, settings, dt, rows=rows)
        if mode_columns == "rank" and not traced:
            out = _trim(jax.tree.map(np.asarray, out))
        return out
    if np.iscomplexobj(snapshots):
        raise ValueError("snapshots must be real")
    x = np.asarray(snapshots, np.float64)
    frames = x if rows else np.swapaxes(x, 1, 2)  # (trials, m, n): a view
    dt = np.broadcast_to(np.asarray(dt, np.float64), (trials,))
    from hosejax.koopman.snapshots import gram_batch  # (it uses this module's pieces)

    return gram_batch(frames, settings, dt, mode_columns)


@functools.partial(jax.jit, static_argnames=("settings", "rows", "path"))
def _vmapped(snapshots, settings, dt, rows=False, path="auto"):
    dt = jnp.broadcast_to(jnp.asarray(dt, jnp.float64), jnp.shape(snapshots)[:1])
    S = jnp.swapaxes(snapshots, 1, 2) if rows else snapshots
    return jax.vmap(lambda s, d: _dmd(s, settings, d, path))(S, dt)


_PER_MODE = ("eigs", "modes", "amplitudes", "mode_norm", "frequency", "omega", "growth_rate")


def _trim(result: DMDResult, width: int | None = None) -> DMDResult:
    """The per-mode fields cut to `width` columns (default: the largest rank, at least 1)."""
    if width is None:
        width = max(int(np.max(result.rank, initial=0)), 1)
    return dataclasses.replace(result, **{k: getattr(result, k)[..., :width] for k in _PER_MODE})


@functools.lru_cache(maxsize=32)
def _sharded_kernel(settings: DMDSettings, devices: tuple):
    from jax.sharding import PartitionSpec

    from hosejax import devices as hdev

    mesh = hdev.batch_mesh(devices)
    # per device a sequential loop (lax.map), not vmap: batched LAPACK calls on several devices at
    # once deadlock jaxlib 0.10's CPU thread pool (see _after); unbatched ones run inline
    per_device = jax.shard_map(
        lambda x, dt: jax.lax.map(lambda sd: _dmd(sd[0], settings, sd[1]), (x, dt)),
        mesh=mesh,
        in_specs=(PartitionSpec("batch"), PartitionSpec("batch")),
        out_specs=PartitionSpec("batch"),
        check_vma=False,
    )
    batch = hdev.batch_sharding(mesh)
    return jax.jit(per_device, in_shardings=batch, out_shardings=batch), batch


def dmd_sharded(
    snapshots, settings: DMDSettings = DMDSettings(), devices=None, dt=1.0
) -> DMDResult:  # noqa: B008
    """`dmd_batch` with the trials split over `devices` (default: all local devices) by `shard_map`.

    On the CPU a vmapped batch runs on one core; hosejax asks JAX for one CPU device per core
    (`hosejax.devices`). The batch is padded to a multiple of the device count with copies of its last
    trial (dropped from the result). Same results as `dmd_batch` (`dt` as there).
    """
    devices = tuple(jax.local_devices() if devices is None else devices)
    x = np.asarray(snapshots)
    if x.ndim != 3:
        raise ValueError(f"snapshots must be (trials, n, m), got {x.shape}")
    trials = x.shape[0]
    dt = np.broadcast_to(np.asarray(dt, np.float64), (trials,))
    size = -(-trials // len(devices)) * len(devices)
    if size != trials:
        x = np.concatenate([x, np.repeat(x[-1:], size - trials, axis=0)])
        dt = np.concatenate([dt, np.repeat(dt[-1:], size - trials)])
    fn, sharding = _sharded_kernel(settings, devices)
    out = fn(jax.device_put(x, sharding), jax.device_put(dt, sharding))
    return out if size == trials else _first(out, trials)


@functools.partial(jax.jit, static_argnums=1)
def _first(tree, count: int):
    return jax.tree.map(lambda a: a[:count], tree)
