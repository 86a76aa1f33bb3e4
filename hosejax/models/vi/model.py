"""`model: oscillator` and `model: circle`: the §1 systems, integrated by the thesis's schemes (the
variational integrators (1.23), (1.71)-(1.72) and the schemes they are compared with)."""

from __future__ import annotations

import dataclasses

import numpy as np

from hosejax.model import Coordinate, Group, Model, ModelLayout
from hosejax.models import shared
from hosejax.models.vi import circle, oscillator
from hosejax.models.vi.circle import CircleParams
from hosejax.models.vi.oscillator import OscillatorParams
from hosejax.settings import REQUIRED, Setting, got

__all__ = ["Oscillator", "Circle", "IntegrateSpec"]

#: the time-stepping schemes of thesis §1, per model
SCHEMES = {
    "oscillator": ("variational", "euler", "rk4", "del", "midpoint", "trapezoid"),
    "circle": ("polar", "euler", "rk4", "del", "midpoint", "trapezoid"),
}
DEFAULT_SCHEMES = {"oscillator": ("variational", "euler"), "circle": ("polar", "rk4")}
INITIAL = {"oscillator": ("x0", "v0"), "circle": ("theta0", "omega0")}
#: bytes per kept step of the step and time coordinates (with their temporaries)
STEP_COORD_BYTES = 32
#: bytes per step and scheme of one parameter point's run: the state (x, y, vx, vy), the velocities,
#: the energy and the constraint computed from it, the stacked schemes and the Newton stepper's status
STEP_BYTES = {"oscillator": 8 * 10, "circle": 8 * 16}


@dataclasses.dataclass(frozen=True)
class IntegrateSpec:
    """The `integrate:` block of a §1 model: fixed-step schemes from one initial condition."""

    h: float
    steps: int
    save_every: int
    schemes: tuple[str, ...]
    x0: float  # oscillator: position; circle: unused
    v0: float  # oscillator: velocity
    theta0: float  # circle: angle of the start (x, y) = (cos theta0, sin theta0)
    omega0: float  # circle: angular velocity at the start
    tol: float  # Newton tolerance of the general stepper
    max_iterations: int
    rolling_window: int  # for the energy plots (Fig 1.6b: 100)

    @property
    def saved(self) -> int:
        return self.steps // self.save_every + 1

    def semantic(self) -> dict:
        return dataclasses.asdict(self)


def _integrate_block(model: str) -> Setting:
    fields = (
        Setting("h", "positive", "step size", REQUIRED, unit="s"),
        Setting("steps", "whole", "number of steps", REQUIRED, minimum=1),
        Setting("save_every", "whole", "keep every k-th step (must divide steps)", 1, minimum=1),
        Setting(
            "schemes",
            "choice_list",
            "the schemes to run",
            DEFAULT_SCHEMES[model],
            choices=SCHEMES[model],
        ),
        Setting("x0", "number", "oscillator: initial position", 0.0, unit="m"),
        Setting("v0", "number", "oscillator: initial velocity", 1.0, unit="m/s"),
        Setting("theta0", "number", "circle: initial angle", 0.0, unit="rad"),
        Setting("omega0", "number", "circle: initial angular velocity", 1.0, unit="rad/s"),
        Setting("tol", "positive", "Newton tolerance of the general stepper", 1e-12),
        Setting(
            "max_iterations", "whole", "Newton iterations of the general stepper", 20, minimum=1
        ),
        Setting(
            "rolling_window", "whole", "window of the energy plots' rolling mean", 100, minimum=1
        ),
    )

    def parse(ctx, path, data, values):
        if data is None:
            raise ctx.error(
                ("compute",), "compute includes integrate: add an integrate: block with h and steps"
            )
        block = ctx.mapping(path, data, tuple(f.key for f in fields))
        for key in ("h", "steps"):
            if key not in block:
                raise ctx.error(
                    path, f"missing key {key!r} (the step size and the number of steps)"
                )
        steps = ctx.whole((*path, "steps"), block["steps"], 1)
        save_every = ctx.whole((*path, "save_every"), block.get("save_every", 1), 1)
        if steps % save_every:
            raise ctx.error((*path, "save_every"), f"must divide steps ({steps}), got {save_every}")
        ctx.check_memory(
            (*path, "steps"),
            f"integrate.steps = {steps:,} ({steps // save_every + 1:,} kept steps)",
            (steps // save_every + 1) * STEP_COORD_BYTES,
            "lower integrate.steps (or keep fewer with save_every), or split the run in time",
        )
        schemes_in = block.get("schemes", list(DEFAULT_SCHEMES[model]))
        if isinstance(schemes_in, str):
            schemes_in = [schemes_in]
        if not isinstance(schemes_in, list) or not schemes_in:
            raise ctx.error(
                (*path, "schemes"), f"expected a list of scheme names, {got(schemes_in)}"
            )
        schemes = []
        for i, name in enumerate(schemes_in):
            if name not in SCHEMES[model]:
                raise ctx.error(
                    (*path, "schemes", i),
                    f"unknown scheme {name!r} for {model}; the schemes are: {', '.join(SCHEMES[model])}",
                )
            if name not in schemes:
                schemes.append(name)
        allowed_ic = INITIAL[model]
        for key in ("x0", "v0", "theta0", "omega0"):
            if key in block and key not in allowed_ic:
                raise ctx.error(
                    (*path, key),
                    f"not an initial condition of {model}; use {' and '.join(allowed_ic)}",
                )
        return IntegrateSpec(
            h=ctx.positive((*path, "h"), block["h"]),
            steps=steps,
            save_every=save_every,
            schemes=tuple(schemes),
            x0=ctx.number((*path, "x0"), block.get("x0", 0.0)),
            v0=ctx.number((*path, "v0"), block.get("v0", 1.0)),
            theta0=ctx.number((*path, "theta0"), block.get("theta0", 0.0)),
            omega0=ctx.number((*path, "omega0"), block.get("omega0", 1.0)),
            tol=ctx.positive((*path, "tol"), block.get("tol", 1e-12)),
            max_iterations=ctx.whole((*path, "max_iterations"), block.get("max_iterations", 20), 1),
            rolling_window=ctx.whole(
                (*path, "rolling_window"), block.get("rolling_window", 100), 1
            ),
        )

    return Setting(
        "integrate",
        "block",
        "the schemes, the step and the initial condition",
        fields=fields,
        parse=parse,
        when="integrate",
    )


class _VI(Model):
    compute = ("integrate",)
    default_compute = ("integrate",)
    legacy_semantic_keys = ("integrate",)
    plot_kinds = ("vi", "vi_trajectory", "vi_energy")
    dims = {
        "scheme": "time-stepping scheme (see the README)",
        "step": "step index n (kept every save_every)",
    }

    def semantic(self, cfg):
        return {"integrate": cfg.integrate.semantic()}

    def memory_terms(self, cfg, group, sizes):
        """Per parameter point: every scheme's whole run (each step, before save_every keeps some)
        and the kept outputs, by integrate.steps."""
        from hosejax.model import item_output_bytes

        it = cfg.integrate
        run = len(it.schemes) * (it.steps + 2) * STEP_BYTES[self.name]
        return {
            "integrate.steps": run + 2 * item_output_bytes(group, sizes),
            "": 8 * (len(group.base_dims) + 2),
        }

    def layout(self, cfg) -> ModelLayout:
        from hosejax.models.vi import kernels

        it = cfg.integrate
        steps = np.arange(0, it.steps + 1, it.save_every, dtype=np.int64)
        coords = (
            Coordinate(
                "scheme", np.array(it.schemes, dtype=object), {"long_name": self.dims["scheme"]}
            ),
            Coordinate("step", steps, {"long_name": self.dims["step"]}),
        )
        statics = (("time", ("step",), steps * it.h, {"long_name": "time t = n h", "units": "s"}),)
        group = Group(
            "vi",
            cfg.axis_names,
            cfg.shape,
            kernels.variables(cfg),
            kernels.per_task(cfg),
            "parameter points",
            chunk_key="chunk",
        )
        return ModelLayout(coords, (group,), statics)

    def kernel(self, cfg, group, task=0):
        from hosejax.models.vi import kernels

        return shared.grid_kernel(cfg, kernels.make_kernel(cfg), self.fixed_params(cfg))

    def plot(self, result, spec, outdir=None):
        """The schemes' figure, `{name: Figure}`; `outdir` is unused (the caller saves)."""
        from hosejax.models.vi import plots

        name = str(result.attrs.get("name", result.path.stem))
        return {name: plots.figure(result, spec, spec.kind or "vi")}


class Oscillator(_VI):
    """The harmonic oscillator (1.16): m x'' = -k x."""

    name = "oscillator"
    description = "harmonic oscillator (1.16), the variational integrators of thesis §1"
    Params = OscillatorParams
    parameters = oscillator.PARAMETERS
    settings = (_integrate_block("oscillator"),)
    example = """\
model: oscillator
grid:
  k: {values: [1.0, 2.0]}
integrate: {h: 0.1, steps: 20, schemes: [variational, euler, rk4, del, midpoint, trapezoid]}
"""


class Circle(_VI):
    """The particle on the unit circle in the potential k/2((x-L)² + y²), §1.1.1."""

    name = "circle"
    description = "particle on the unit circle in the potential k/2((x-L)^2+y^2), thesis §1.1.1"
    Params = CircleParams
    parameters = circle.PARAMETERS
    settings = (_integrate_block("circle"),)
    example = """\
model: circle
grid:
  L: {values: [0.0, 0.5]}
integrate: {h: 0.1, steps: 20, schemes: [polar, euler, rk4, del, midpoint, trapezoid]}
"""


def _declare(model_cls) -> dict:
    import types

    from hosejax.models.vi import kernels

    return {"integrate": kernels.variables(types.SimpleNamespace(model=model_cls.name))}


Oscillator.variables = _declare(Oscillator)
Circle.variables = _declare(Circle)
