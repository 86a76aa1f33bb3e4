"""The gallery: every figure `make run` draws, what it shows and the thesis figure it stands for.

`ENTRIES` lists them in the order `make run` draws them, each by its path under the output folder
(`sweeps/`); `gallery_markdown` writes the docs' gallery page from it (the MkDocs hook calls it at
every build, with the figures that the last `make run` left in `sweeps/`). The figure tests check
that every figure a shipped config draws has an entry here.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

__all__ = ["Entry", "ENTRIES", "entry", "gallery_markdown"]


@dataclass(frozen=True)
class Entry:
    """One figure: `path` under the output folder, the `thesis` figure it stands for (or what it
    goes beyond), its `section` of the gallery and one `sentence` saying what it shows."""

    path: str
    thesis: str
    section: str
    sentence: str

    @property
    def stem(self) -> str:
        return Path(self.path).stem


_VI = "§1 Variational integrators"
_T3 = "§3 The 3-point stretching tube"
_BEYOND = "Beyond the thesis: the m-point tube, pipe flutter, inverse problems"
_K = "§5 Camera and Koopman analysis"

ENTRIES: tuple[Entry, ...] = (
    Entry(
        "fig1_1.png",
        "Fig 1.1",
        _VI,
        "The harmonic oscillator over 500 s and over its first five periods: the variational "
        "integrator (1.23) keeps a constant amplitude while explicit Euler's grows to 10^48 m "
        "(a symmetric-log axis holds both).",
    ),
    Entry(
        "fig1_2.png",
        "Fig 1.2",
        _VI,
        "Total energy: Euler's grows by 1 + h²k/m = 1.25 a step (log axis); the variational "
        "integrator's, on a linear axis, oscillates in a fixed band around a constant rolling "
        "mean.",
    ),
    Entry(
        "fig1_3.png",
        "Fig 1.3",
        _VI,
        "A particle on the unit circle in an origin-centred potential: explicit Euler (h = 0.1)"
        " spirals off the circle to r = 3.4 m within 58 steps.",
    ),
    Entry(
        "fig1_4.png",
        "Fig 1.4",
        _VI,
        "After 20,000 steps at h = 0.5, RK4 has wandered into an annulus 0.6 ≤ r ≤ 1.46 m while"
        " the variational integrator (1.72) stays on the unit circle to rounding.",
    ),
    Entry(
        "fig1_5.png",
        "Fig 1.5",
        _VI,
        "Energy of the circle runs: RK4's drifts (its rolling mean from 0.73 to 0.99 J) and its"
        " oscillation grows; the variational integrator's is constant to rounding.",
    ),
    Entry(
        "fig1_6.png",
        "Fig 1.6",
        _VI,
        "The potential centred at (1, 0): (a) the particle swings like a pendulum within ±60° "
        "in the positive-x half; (b) its energy oscillates, but the rolling mean over 100 steps"
        " stays constant and does not drift.",
    ),
    Entry(
        "fig3_1.png",
        "Fig 3.1",
        _T3,
        "Trajectories of (3.38) from x = 0 for initial velocities from 10 to -25, coloured by "
        "the equilibrium each settles on: most reach the stable foci x = 8.0 or -2.3; the "
        "fastest negative starts run into the singular point.",
    ),
    Entry(
        "fig3_2.png",
        "Fig 3.2",
        _T3,
        "Real equilibria against the flow speed u0: one non-zero root becomes three at the "
        "saddle-node fold, marked at u0 = 0.300895 m/s as (3.48) predicts.",
    ),
    Entry(
        "fig3_3.png",
        "Fig 3.3",
        _T3,
        "Equilibria (a) and the real parts of their two characteristic roots (b) against u0: x "
        "= 0 hands its stability to branch 1 at the transcritical crossing u0 = 0.12138 m/s, "
        "and a stable and an unstable branch are born at the fold.",
    ),
    Entry(
        "fig3_4.png",
        "Fig 3.4",
        _T3,
        "The same against the tube's linear density α: no equilibrium moves and no root crosses"
        " Re r = 0, since the cubic (3.45) does not depend on α.",
    ),
    Entry(
        "fig3_5.png",
        "Fig 3.5",
        _T3,
        "The same against the stretch stiffness ξ at u0 = 1 m/s: the fold at ξ = 11.10 N, and x"
        " = 0 turning stable past the transcritical crossing at ξ = 65.87 N, the opposite of "
        "Fig 3.3.",
    ),
    Entry(
        "fig3_6.png",
        "Fig 3.6",
        _T3,
        "Equilibrium surfaces over (u0, ξ): x = 0 and branch 1 exist everywhere, branches 2 and"
        " 3 are born together on the saddle-node curve (drawn where they meet), and a larger ξ "
        "needs a larger u0 for the fold; the dashed line is where branches 0 and 1 exchange "
        "stability.",
    ),
    Entry(
        "fig3_6_folds.png",
        "beyond Fig 3.6",
        _T3,
        "The number of real roots of the cubic (3.45) over (u0, ξ), with the saddle-node curve "
        "separating the one-root and three-root regions.",
    ),
    Entry(
        "fig3_7.png",
        "Fig 3.7",
        _T3,
        "The same over (u0, ρ): the mirror of Fig 3.6, a denser fluid folds at a smaller u0, "
        "with branches 2 and 3 meeting at x = -4.49 along the fold.",
    ),
    Entry(
        "fig3_7_folds.png",
        "beyond Fig 3.7",
        _T3,
        "The number of real roots of the cubic (3.45) over (u0, ρ), with the saddle-node curve.",
    ),
    Entry(
        "fig3_8.png",
        "Fig 3.8",
        _T3,
        "Re r of the upper equilibrium (branch 1) over (u0, ξ) against the plane Re r = 0: the "
        "black curve where its larger root crosses the plane (also projected on the floor) is "
        "where the branch becomes stable, at a larger u0 for a larger ξ.",
    ),
    Entry(
        "fig3_9.png",
        "Fig 3.9",
        _T3,
        "Re r of x = 0 and of branch 1: the surfaces meet in a line inside the plane Re r = 0, "
        "exactly where branch 1 crosses x = 0, so a stable non-negative equilibrium always "
        "exists.",
    ),
    Entry(
        "surface4d_stable.png",
        "beyond Figs 3.6–3.9",
        _T3,
        "The number of stable equilibria over (u0, ξ) in a 3 × 3 grid of (ρ, F1) slices of a "
        "32⁴-point sweep.",
    ),
    Entry(
        "surface4d_largest_stable.png",
        "beyond Figs 3.6–3.9",
        _T3,
        "The largest stable equilibrium over (u0, ξ) in the same (ρ, F1) slices.",
    ),
    Entry(
        "mpoint_refinement.png",
        "beyond the thesis (§4, set up but not analysed)",
        _BEYOND,
        "The m-point tube for n = 2 … 8 segments, at fixed h (solid) and fixed length (dashed):"
        " x = 0 loses stability at u0 ≈ 0.121–0.123 m/s for every n; the first Hopf point, the "
        "stable equilibria and the number of equilibria found against n.",
    ),
    Entry(
        "flutter_map.png",
        "beyond the thesis (Païdoussis's stability maps)",
        _BEYOND,
        "Critical flow velocity of the 16-joint articulated pipe against the mass ratio β, one "
        "curve per gravity parameter γ, as Païdoussis draws it: the S-shaped jumps where the "
        "pipe loses and regains stability, and where no flutter occurs below the search limit.",
    ),
    Entry(
        "flutter_map_map.png",
        "beyond the thesis (Païdoussis's stability maps)",
        _BEYOND,
        "The same critical flow velocity as a map over (β, γ), the cells without flutter up to "
        "the search limit hatched.",
    ),
    Entry(
        "flutter_limit_cycle_limit_cycle.png",
        "beyond the thesis",
        _BEYOND,
        "Past u_cf = 5.215 the 4-joint pipe settles on a limit cycle whose amplitude follows "
        "the Hopf law a√(u − u_cf), at a frequency near the linear flutter frequency 12.60; "
        "below u_cf the motion decays.",
    ),
    Entry(
        "fold_at_half_loss.png",
        "beyond the thesis (inverse problems)",
        _BEYOND,
        "The fit that puts the saddle-node fold at u0 = 0.5 m/s: the loss against the "
        "iteration, the optimizer's steps then the Levenberg–Marquardt polish, the switch "
        "marked.",
    ),
    Entry(
        "fit_equilibria_loss.png",
        "beyond the thesis (inverse problems)",
        _BEYOND,
        "The fit of ξ to measured equilibria: the loss (residuals in units of the measurement "
        "error σ) against the iteration, with the switch to Levenberg–Marquardt marked.",
    ),
    Entry(
        "fit_equilibria_data.png",
        "beyond the thesis (inverse problems)",
        _BEYOND,
        "(a) The measured equilibria (±σ) on the fitted model's branch; (b) the residuals in "
        "units of σ, with the ±1σ band.",
    ),
    Entry(
        "synthetic/koopman_eigenvalues.png",
        "Fig 5.9",
        _K,
        "Koopman (DMD) eigenvalues of a synthetic stereo film of a tube rotating at 0.5 rad/s, "
        "against the unit circle: only the rotation passes the leading-mode test (it persists "
        "over the record and is large); the large noise modes die out within frames.",
    ),
    Entry(
        "synthetic/koopman_modes.png",
        "Fig 5.10",
        _K,
        "The leading Koopman mode of the synthetic film as a tube shape (the rotation's quarter"
        " sine), beside the mean shape.",
    ),
    Entry(
        "synthetic/koopman_spectrum.png",
        "Fig 5.11",
        _K,
        "Mode norm against frequency for the synthetic film: the rotation at 0.0796 Hz stands "
        "out above the 2% norm threshold, below the Nyquist frequency.",
    ),
    Entry(
        "flapping/koopman_eigenvalues.png",
        "beyond Fig 5.9",
        _K,
        "Koopman eigenvalues of the flapping pipe past its flutter boundary, filmed, tracked "
        "and analysed: the flapping frequency and its second harmonic on the unit circle.",
    ),
    Entry(
        "flapping/koopman_modes.png",
        "beyond Fig 5.10",
        _K,
        "The flapping pipe's two leading modes as shapes: the flapping and its second harmonic.",
    ),
    Entry(
        "flapping/koopman_spectrum.png",
        "beyond Fig 5.11",
        _K,
        "The flapping pipe's spectrum in its dimensionless time: ω = 12.48 per unit τ, the "
        "simulated flapping frequency, and its harmonic at 24.94.",
    ),
)


def entry(path: str) -> Entry:
    """The entry of a figure by its path under the output folder (`KeyError` if it has none)."""
    for e in ENTRIES:
        if e.path == path:
            return e
    raise KeyError(path)


def image_name(e: Entry) -> str:
    """The file name of a figure in the built site's gallery folder."""
    return e.path.replace("/", "_")


def gallery_markdown(present: set[str], folder: str = "gallery") -> str:
    """The gallery page's body: per section, each figure's sentence and thesis figure, with its
    image (`folder/NAME`) when its path is in `present` (the figures a `make run` left)."""
    out: list[str] = []
    missing = [e for e in ENTRIES if e.path not in present]
    if missing:
        out.append(
            f"!!! note\n    {len(missing)} of the {len(ENTRIES)} figures are not in this build: "
            "they are drawn by `make run` (into `sweeps/`); run it, then `make docs`.\n"
        )
    section = None
    for e in ENTRIES:
        if e.section != section:
            section = e.section
            out.append(f"## {section}\n")
        out.append(f"### `{e.path}` ({e.thesis})\n\n{e.sentence}\n")
        if e.path in present:
            out.append(f"![{e.stem}: {e.thesis}]({folder}/{image_name(e)})\n")
    return "\n".join(out)
