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
        "The harmonic oscillator's trajectory: the variational integrator (1.23) keeps a constant "
        "amplitude while the explicit Euler method's amplitude grows without bound.",
    ),
    Entry(
        "fig1_2.png",
        "Fig 1.2",
        _VI,
        "Total energy of the same runs: Euler's energy grows exponentially, the variational "
        "integrator's oscillates with a small amplitude that never grows.",
    ),
    Entry(
        "fig1_3.png",
        "Fig 1.3",
        _VI,
        "A particle constrained to the unit circle in an origin-centred potential: the Euler method "
        "spirals away from the circle within a few dozen steps.",
    ),
    Entry(
        "fig1_4.png",
        "Fig 1.4",
        _VI,
        "The same problem over 20,000 steps: RK4 drifts off the constraint while the variational "
        "integrator stays on the unit circle.",
    ),
    Entry(
        "fig1_5.png",
        "Fig 1.5",
        _VI,
        "Energy of the circle runs: RK4's energy drifts and its oscillation grows, the variational "
        "integrator's stays bounded (symplecticity).",
    ),
    Entry(
        "fig1_6.png",
        "Fig 1.6",
        _VI,
        "The off-centre potential: (a) the particle swings like a pendulum in the positive-x "
        "half; (b) its energy oscillates but its rolling mean over 100 steps is constant.",
    ),
    Entry(
        "fig3_1.png",
        "Fig 3.1",
        _T3,
        "Trajectories of the 3-point tube (3.38) from x = 0 for a range of initial velocities, "
        "coloured by the equilibrium each one settles on.",
    ),
    Entry(
        "fig3_2.png",
        "Fig 3.2",
        _T3,
        "Real equilibria against the flow speed u0: one non-zero root turns into three at the "
        "saddle-node fold u0 = 0.300895 (3.48), marked with its value.",
    ),
    Entry(
        "fig3_3.png",
        "Fig 3.3",
        _T3,
        "Equilibria and the real parts of their characteristic roots against u0: x = 0 loses "
        "stability where another branch crosses it (a transcritical exchange).",
    ),
    Entry(
        "fig3_4.png",
        "Fig 3.4",
        _T3,
        "The same against the tube's linear mass α: the equilibria do not move and no root "
        "crosses Re r = 0, since the cubic (3.45) does not depend on α.",
    ),
    Entry(
        "fig3_5.png",
        "Fig 3.5",
        _T3,
        "The same against the stretch stiffness ξ: x = 0 is unstable at small ξ and becomes "
        "stable as ξ grows, the opposite of Fig 3.3.",
    ),
    Entry(
        "fig3_6.png",
        "Fig 3.6",
        _T3,
        "Equilibrium surfaces over (u0, ξ) with the saddle-node curve where two branches meet: "
        "a larger ξ needs a larger u0 for the fold.",
    ),
    Entry(
        "fig3_6_folds.png",
        "beyond Fig 3.6",
        _T3,
        "The number of real equilibria over (u0, ξ) with the exact saddle-node curves "
        "(discriminant of (3.45) = 0).",
    ),
    Entry(
        "fig3_7.png",
        "Fig 3.7",
        _T3,
        "Equilibrium surfaces over (u0, ρ): the mirror of Fig 3.6, a denser fluid folds at a "
        "smaller u0.",
    ),
    Entry(
        "fig3_7_folds.png",
        "beyond Fig 3.7",
        _T3,
        "The number of real equilibria over (u0, ρ) with the saddle-node curves.",
    ),
    Entry(
        "fig3_8.png",
        "Fig 3.8",
        _T3,
        "Real parts of the characteristic roots of the upper equilibrium over (u0, ξ) against the "
        "plane Re r = 0, with the curve where it becomes stable.",
    ),
    Entry(
        "fig3_9.png",
        "Fig 3.9",
        _T3,
        "Re r of x = 0 and of the branch that crosses it: the two surfaces meet in a line inside "
        "the plane Re r = 0, so a stable non-negative equilibrium always exists.",
    ),
    Entry(
        "surface4d_stable.png",
        "beyond Figs 3.6–3.9",
        _T3,
        "The number of stable equilibria over (u0, ξ) in slices of (ρ, F1): 32⁴ points at once.",
    ),
    Entry(
        "surface4d_largest_stable.png",
        "beyond Figs 3.6–3.9",
        _T3,
        "The largest stable equilibrium over (u0, ξ) in slices of (ρ, F1).",
    ),
    Entry(
        "mpoint_refinement.png",
        "beyond the thesis (§4, set up but not analysed)",
        _BEYOND,
        "The m-point tube for n = 2 … 8 segments at fixed h and fixed length: where x = 0 loses "
        "stability, the first Hopf point, and how many equilibria the search finds.",
    ),
    Entry(
        "flutter_map.png",
        "beyond the thesis (Païdoussis's stability maps)",
        _BEYOND,
        "Critical flow velocity u_cf of the articulated pipe against the mass ratio β, one curve per "
        "gravity parameter γ.",
    ),
    Entry(
        "flutter_map_map.png",
        "beyond the thesis (Païdoussis's stability maps)",
        _BEYOND,
        "The same critical flow velocity as a map over (β, γ).",
    ),
    Entry(
        "flutter_limit_cycle_limit_cycle.png",
        "beyond the thesis",
        _BEYOND,
        "Nonlinear runs across the flutter boundary: below u_cf the motion decays, above it the "
        "pipe settles on a limit cycle near the linear flutter frequency.",
    ),
    Entry(
        "fold_at_half_loss.png",
        "beyond the thesis (inverse problems)",
        _BEYOND,
        "The fit that puts the saddle-node fold at u0 = 0.5: its loss against the optimizer's "
        "steps.",
    ),
    Entry(
        "fit_equilibria_loss.png",
        "beyond the thesis (inverse problems)",
        _BEYOND,
        "The fit of ξ to measured equilibria: its loss against the optimizer's steps.",
    ),
    Entry(
        "fit_equilibria_data.png",
        "beyond the thesis (inverse problems)",
        _BEYOND,
        "The measured equilibria with the fitted model's, and the residuals in units of the "
        "measurement error σ.",
    ),
    Entry(
        "synthetic/koopman_eigenvalues.png",
        "Fig 5.9",
        _K,
        "Koopman (DMD) eigenvalues of a synthetic stereo film of a tube rotating at a known rate, "
        "against the unit circle; the leading modes marked.",
    ),
    Entry(
        "synthetic/koopman_modes.png",
        "Fig 5.10",
        _K,
        "The leading Koopman modes of the synthetic film as tube shapes.",
    ),
    Entry(
        "synthetic/koopman_spectrum.png",
        "Fig 5.11",
        _K,
        "Frequency and magnitude of the Koopman modes of the synthetic film: the rotation's "
        "frequency stands out.",
    ),
    Entry(
        "flapping/koopman_eigenvalues.png",
        "beyond Fig 5.9",
        _K,
        "Koopman eigenvalues of the flapping pipe past its flutter boundary, filmed, tracked and "
        "analysed.",
    ),
    Entry(
        "flapping/koopman_modes.png",
        "beyond Fig 5.10",
        _K,
        "The leading Koopman modes of the flapping pipe as shapes.",
    ),
    Entry(
        "flapping/koopman_spectrum.png",
        "beyond Fig 5.11",
        _K,
        "The flapping pipe's Koopman spectrum: its flutter frequency.",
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
