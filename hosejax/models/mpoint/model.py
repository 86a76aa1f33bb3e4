"""`model: mpoint`: the m-point stretching tube (4.1)-(4.9), thesis §4, equations by autodiff."""

from __future__ import annotations

import dataclasses

import numpy as np

from hosejax.model import Coordinate, Group, GroupKernel, Model, ModelLayout, Residual, Variable
from hosejax.models import shared
from hosejax.models.mpoint.settings import (
    MAX_ROOTS,
    MAX_SEGMENTS,
    SCALINGS,
    STRUCTURE,
    _check_starts,
    _n_segments,
    _scalings,
    _search_memory,
    _study,
)
from hosejax.models.tube3.model import STABLE_FLAGS
from hosejax.models.tube3.params import PARAMETERS, Tube3Params
from hosejax.numerics.roots import Search
from hosejax.settings import REQUIRED, Setting

__all__ = ["MPoint"]

F8, I1, I4 = np.dtype("f8"), np.dtype("i1"), np.dtype("i4")


class MPoint(Model):
    """The m-point tube: n segments, dofs x_1..x_{n-1} (4.1), one equation (4.9) per interior point."""

    name = "mpoint"
    description = "the m-point stretching tube (4.1)-(4.9), equations by autodiff"
    Params = Tube3Params
    parameters = PARAMETERS
    compute = ("equilibria", "stability", "trajectories")
    default_compute = ("equilibria", "stability")
    settings = (
        Setting(
            "study",
            "choice",
            "`refinement`: the study over segment counts (then n_segments is a list)",
            None,
            choices=("refinement",),
            parse=_study,
        ),
        Setting(
            "n_segments",
            "whole",
            "number of segments n (n - 1 dofs; a list for the study)",
            REQUIRED,
            minimum=2,
            maximum=MAX_SEGMENTS,
            parse=_n_segments,
        ),
        *STRUCTURE,
        Setting(
            "scalings",
            "choice_list",
            "the study's scalings: fixed_h, fixed_length (h = L/n)",
            SCALINGS,
            choices=SCALINGS,
            parse=_scalings,
        ),
    )
    point_options = (
        Setting(
            "n_segments",
            "whole",
            "mpoint: number of segments (>= 2; N - 1 dofs)",
            None,
            minimum=2,
            maximum=MAX_SEGMENTS,
        ),
        Setting(
            "mu_closure",
            "choice",
            "mpoint: pressure multipliers (default uniform)",
            "uniform",
            choices=("uniform", "momentum"),
        ),
        Setting(
            "starts",
            "whole",
            "mpoint: Newton starts in the search box (default 256)",
            256,
            minimum=1,
        ),
        Setting("box", "positive", "mpoint: search equilibria with |x_i| <= B (default 12)", 12.0),
        Setting(
            "max_roots",
            "whole",
            "mpoint: report at most K equilibria (default 64)",
            64,
            minimum=1,
            maximum=MAX_ROOTS,
        ),
    )
    fit_settings = (
        Setting(
            "n_segments",
            "whole",
            "number of segments n (n - 1 dofs)",
            3,
            minimum=2,
            maximum=MAX_SEGMENTS,
            hint="the Jacobians are dense (2(n-1))^2 per Newton start; use fewer segments",
        ),
        *STRUCTURE,
    )
    scan_samples = 201
    legacy_semantic_keys = ("mpoint",)
    variables = {
        "equilibria": (
            Variable(
                "x_eq",
                ("branch", "dof"),
                F8,
                "equilibrium displacement",
                comment="equilibrium x_1..x_{n-1} of (4.9) (NaN: no more found)",
            ),
            Variable(
                "eq_residual",
                ("branch",),
                F8,
                "equilibrium residual",
                comment="max |R(x_eq, 0, 0)| of the equilibrium",
            ),
            Variable(
                "n_equilibria",
                (),
                I4,
                "number of equilibria",
                comment="distinct equilibria found in the box (may exceed branch)",
            ),
            Variable(
                "n_converged",
                (),
                I4,
                "converged Newton starts",
                comment="Newton starts that converged",
            ),
        ),
        "stability": (
            Variable(
                "eig_re",
                ("branch", "mode"),
                F8,
                "eigenvalue, real part",
                comment="real part of the eigenvalues of the linearization",
            ),
            Variable(
                "eig_im",
                ("branch", "mode"),
                F8,
                "eigenvalue, imaginary part",
                comment="imaginary part of the eigenvalues",
            ),
            Variable(
                "stable",
                ("branch",),
                I1,
                "stability",
                flags=STABLE_FLAGS,
                comment="1 stable (every Re < 0), 0 unstable, -1 no equilibrium",
            ),
        ),
        "trajectories": shared.trajectory_variables(
            "x_i(tau) of (4.9); NaN after the solve stopped", ("dof",), "A + 1 + beta Z x reached 0"
        ),
    }
    dims = {
        "branch": "0: x = 0; then the other equilibria found, by descending mean of x",
        "dof": "the dofs x_1 .. x_{n-1} of (4.1)",
        "mode": "the 2(n-1) eigenvalues of the linearization, by descending real part",
    }
    plot_kinds = ("refinement",)
    example = """\
model: mpoint
n_segments: 3
search: {starts: 16, max_roots: 8}
grid:
  u0: {start: 0.1, stop: 0.5, num: 3}
compute: [equilibria, stability, trajectories]
trajectories: {t1: 0.5, saveat: {num: 3}, x0: {values: [0.0]}, xdot0: {values: [1.0]}}
"""

    def needs_grid(self, compute):
        return True

    def check_fit(self, settings):
        return {**settings, "search": settings["search"] or Search()}

    def fit_memory(self, settings) -> dict[str, int]:
        """Bytes one equilibrium search of a fit needs, by key (see `memory_terms`)."""
        return _search_memory(settings["n_segments"] - 1, settings["search"] or Search())

    def check_config(self, reader, data, settings, axes, fixed):
        settings = dict(settings)
        if settings["search"] is None:
            settings["search"] = Search()
        n = settings["n_segments"]
        if settings["study"] == "refinement":
            if len(axes) != 1:
                raise reader.error(
                    ("grid",), "the refinement study needs exactly one grid axis (e.g. u0)"
                )
            if any(a.name == "h" for a in axes):
                raise reader.error(
                    ("grid",),
                    "h is set by the scaling in the refinement study; sweep another parameter",
                )
            settings["n_segments_list"] = n
            settings["n_segments"] = n[0]
        else:
            settings["n_segments_list"] = ()
            settings["scalings"] = ()
        _check_starts(reader, settings)
        return settings

    def semantic(self, cfg):
        return {
            "mpoint": {
                "n_segments": cfg.n_segments,
                "mu_closure": cfg.mu_closure,
                "search": dataclasses.asdict(cfg.search),
            }
        }

    # -- sweeps ------------------------------------------------------------------------------------

    def memory_terms(self, cfg, group, sizes):
        terms = super().memory_terms(cfg, group, sizes)
        if group.name == "refine":  # every scaling of the largest segment count, on the grid's axis
            d = max(cfg.n_segments_list) - 1
            points = cfg.size
            return {
                "": terms[""] * points,
                **{k: v * points for k, v in _search_memory(d, cfg.search).items()},
            }
        d = cfg.n_segments - 1
        if group.name == "traj":  # the settled branch: the same search at t1
            terms = shared.trajectory_memory(cfg, group, sizes, d)
        for key, nbytes in _search_memory(d, cfg.search).items():
            terms[key] = terms.get(key, 0) + nbytes
        return terms

    def layout(self, cfg) -> ModelLayout:
        from hosejax.models.mpoint import kernels

        if cfg.study == "refinement":
            coords = (
                Coordinate(
                    "n_segments",
                    np.asarray(cfg.n_segments_list, np.int32),
                    {"long_name": "number of segments n of the m-point tube"},
                ),
                Coordinate(
                    "scaling",
                    np.array(cfg.scalings, dtype=object),
                    {"long_name": "fixed_h: h as given; fixed_length: h = L/n, L = n_0 h"},
                ),
            )
            group = Group(
                "refine",
                ("n_segments", "scaling"),
                (len(cfg.n_segments_list), len(cfg.scalings)),
                kernels.refinement_variables(cfg),
                len(cfg.scalings),
                "(n, scaling) cases",
                varying=True,
                single_device=True,
            )
            return ModelLayout(coords, (group,))
        grid_vars = ()
        if "equilibria" in cfg.compute:
            grid_vars = self.variables["equilibria"]
            if "stability" in cfg.compute:
                grid_vars += self.variables["stability"]
        coords, groups, statics = [], [], []
        for dim, n in kernels.dims(cfg).items():
            if dim == "branch" and not grid_vars:
                continue  # trajectories only
            coords.append(
                Coordinate(dim, np.arange(n, dtype=np.int32), {"long_name": self.dims[dim]})
            )
        # Newton and LAPACK eigensolves inside loops deadlock XLA:CPU when sharded over several host
        # devices, so these groups run on one device
        if grid_vars:
            groups.append(shared.grid_group(cfg, grid_vars, single_device=True))
        if cfg.trajectories is not None:
            tc, ts = shared.trajectory_layout(cfg)
            coords += tc
            statics += ts
            groups.append(
                shared.trajectory_group(cfg, self.variables["trajectories"], single_device=True)
            )
        shrink = (("branch", "n_equilibria"),) if grid_vars else ()
        return ModelLayout(tuple(coords), tuple(groups), tuple(statics), shrink)

    def kernel(self, cfg, group, task=0) -> GroupKernel:
        from hosejax.models.mpoint import kernels

        fixed = self.fixed_params(cfg)
        if group.name == "refine":
            # task k covers all scalings of segment count n_segments_list[k]: rows are scaling indices
            n = cfg.n_segments_list[task]

            def inputs(a, b):
                return (np.arange(a, b) % len(cfg.scalings)).astype(np.float64)[:, None]

            return GroupKernel(kernels.make_refinement_kernel(cfg, n), (fixed,), inputs)
        if group.name == "grid":
            return shared.grid_kernel(cfg, kernels.make_grid_kernel(cfg), fixed)
        if group.name == "traj":
            import jax.numpy as jnp

            from hosejax.models.mpoint import equations as mpoint

            m = kernels.model_of(cfg)
            system = mpoint.system(m, jnp.asarray(cfg.search.start_points(m.dof)), cfg.search)
            return shared.trajectory_kernel(cfg, system, fixed, squeeze=False)
        raise ValueError(f"unknown group {group.name!r}")

    def plot(self, result, spec, outdir=None):
        """The refinement study's figure, `{name: Figure}` (None: the generic figures); `outdir` is
        unused (the caller saves)."""
        from hosejax.models.mpoint import plots

        if not plots.is_refinement(result):
            return None
        name = str(result.attrs.get("name", result.path.stem))
        return {name: plots.figure(result, spec)}

    # -- physics and reports -----------------------------------------------------------------------

    def structure(self, options):
        """The `equations.MPoint` of `options` (a config or the point options)."""
        from hosejax.models.mpoint.equations import MPoint as Structure

        n, closure = _get(options, "n_segments"), _get(options, "mu_closure") or "uniform"
        return Structure(n, closure)

    def residual(self, options) -> Residual:
        from hosejax.models.mpoint import equations as mpoint

        m = self.structure(options)
        return Residual(
            f"mpoint(n={m.n_segments}, {m.mu_closure})",
            m.dof,
            lambda x, xp, xpp, p: mpoint.residual(m, x, xp, xpp, p),
            lambda x, p: mpoint.steady_residual(m, x, p),
        )

    def equilibria(self, p, options):
        """Every equilibrium the search finds at `p`: (max_roots, dof), NaN rows (one compile per
        structure and search)."""
        import jax
        import jax.numpy as jnp

        from hosejax.models.mpoint import equations as mpoint

        m, search = self.structure(options), _get(options, "search") or Search()
        key = (m.n_segments, m.mu_closure, search)
        if key not in _ANALYZE:
            starts = jnp.asarray(search.start_points(m.dof))
            _ANALYZE[key] = jax.jit(lambda q: mpoint.analyze(m, q, starts, search)["x"])
        return np.asarray(_ANALYZE[key](p), np.float64)

    def event_scan(self, p, axis, start, stop, options):
        from hosejax.models.mpoint import events

        return events.scan(
            self.structure(options),
            p,
            axis,
            start,
            stop,
            num=self.scan_samples,
            search=_get(options, "search"),
        )

    def title(self, options):
        return f"{_get(options, 'n_segments')}-segment tube (4.9), mu closure {_get(options, 'mu_closure')}"

    def describe_options(self, options):
        return {
            "n_segments": _get(options, "n_segments"),
            "mu_closure": _get(options, "mu_closure"),
        }

    def point(self, p, options):
        from hosejax.models.mpoint import report

        return report.point(p, options)

    def format_point(self, result):
        from hosejax.models.mpoint import report

        return report.format_point(result)

    def scan(self, p, axis, start, stop, num, options):
        from hosejax.models.mpoint import events, report

        structure, search = report.from_options(options)  # checks the options (usage errors)
        return events.scan(structure, p, axis, start, stop, num, search)


_ANALYZE: dict = {}  # compiled equilibrium searches, by structure and search


def _get(options, key):
    """A setting from a config (attribute) or from a mapping of options."""
    if isinstance(options, dict):
        return options.get(key)
    return getattr(options, key, None)
