"""The models a sweep can run: their parameters (with units and valid ranges), defaults, parameter
pytree and what can be computed for them. Configs and the CLI look models up here."""

from __future__ import annotations

import dataclasses

from hosejax.models.tube3.params import PARAMETER_INFO, THESIS_DEFAULTS, Tube3Params, check_parameter

__all__ = ["ModelInfo", "MODELS", "get"]


@dataclasses.dataclass(frozen=True)
class ModelInfo:
    name: str
    description: str
    params_class: type
    parameters: dict  # name -> (description, unit, valid range as text, lower bound, strict?)
    defaults: dict[str, float]
    compute: tuple[str, ...]  # what a sweep may compute
    default_compute: tuple[str, ...]

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.parameters)

    def check(self, name: str, value) -> None:
        check_parameter(name, value, self.parameters)


def _vi_models() -> dict[str, ModelInfo]:
    from hosejax.models.vi.circle import CircleParams
    from hosejax.models.vi.oscillator import OscillatorParams

    oscillator = ModelInfo(
        name="oscillator",
        description="harmonic oscillator (1.16), the variational integrators of thesis §1",
        params_class=OscillatorParams,
        parameters={
            "m": ("mass", "kg", "> 0", 0.0, True),
            "k": ("spring constant", "N/m", "> 0", 0.0, True),
        },
        defaults={"m": 1.0, "k": 1.0},
        compute=("integrate",),
        default_compute=("integrate",),
    )
    circle = ModelInfo(
        name="circle",
        description="particle on the unit circle in the potential k/2((x-L)^2+y^2), thesis §1.1.1",
        params_class=CircleParams,
        parameters={
            "m": ("mass", "kg", "> 0", 0.0, True),
            "k": ("spring constant", "N/m", ">= 0", 0.0, False),
            "L": ("centre of the potential on the x axis", "m", "any finite value", None, False),
        },
        defaults={"m": 1.0, "k": 1.0, "L": 0.0},
        compute=("integrate",),
        default_compute=("integrate",),
    )
    return {"oscillator": oscillator, "circle": circle}


TUBE3 = ModelInfo(
    name="tube3",
    description="the 3-point stretching tube (3.38)",
    params_class=Tube3Params,
    parameters=PARAMETER_INFO,
    defaults=THESIS_DEFAULTS,
    compute=("equilibria", "stability", "folds", "trajectories"),
    default_compute=("equilibria", "stability"),
)

MPOINT = ModelInfo(
    name="mpoint",
    description="the m-point stretching tube (4.1)-(4.9), equations by autodiff",
    params_class=Tube3Params,
    parameters=PARAMETER_INFO,
    defaults=THESIS_DEFAULTS,
    compute=("equilibria", "stability", "trajectories"),
    default_compute=("equilibria", "stability"),
)


def _articulated() -> ModelInfo:
    from hosejax.models.pipes.articulated import PipeParams

    return ModelInfo(
        name="articulated",
        description="the articulated cantilevered pipe conveying fluid (Benjamin 1961): flutter",
        params_class=PipeParams,
        parameters={
            "u": ("dimensionless flow velocity (M/EI)^1/2 U L", "1", ">= 0", 0.0, False),
            "beta": ("mass ratio M/(M+m), at most 1", "1", "> 0", 0.0, True),
            "gamma": ("gravity (M+m) g L^3/EI, > 0 hanging", "1", "any finite value", None, False),
            "alpha": ("Kelvin-Voigt damping", "1", ">= 0", 0.0, False),
            "sigma": ("external damping", "1", ">= 0", 0.0, False),
        },
        defaults={"u": 0.0, "beta": 0.2, "gamma": 0.0, "alpha": 0.0, "sigma": 0.0},
        compute=("stability", "critical_flow", "limit_cycle"),
        default_compute=("critical_flow",),
    )


MODELS: dict[str, ModelInfo] = {
    "tube3": TUBE3,
    "mpoint": MPOINT,
    **_vi_models(),
    "articulated": _articulated(),
}


def get(name: str) -> ModelInfo:
    return MODELS[name]
