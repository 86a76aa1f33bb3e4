"""`model: oscillator` / `model: circle` sweeps: file contents vs direct scheme calls and exact oracles."""

import re

import numpy as np
import pytest
import xarray as xr

from hosejax.models.vi import circle, oscillator
from hosejax.models.vi import schemes as sch
from hosejax.sweep.config import ConfigError, parse_config
from hosejax.sweep.runner import run_sweep


def _run(tmp_path, text, name="v"):
    cfg = parse_config(text + f"output: {tmp_path / name}.h5\n")
    summary = run_sweep(cfg)
    assert summary.status == "complete"
    return xr.open_dataset(tmp_path / f"{name}.h5", engine="h5netcdf")


def test_oscillator_file_matches_the_schemes_and_the_exact_energy_factors(tmp_path):
    ds = _run(
        tmp_path,
        "model: oscillator\ngrid: {k: {values: [0.5, 1.0, 2.0]}}\n"
        "integrate: {h: 0.5, steps: 400, x0: 0.0, v0: 1.0, schemes: [variational, euler, rk4, del]}\n",
    )
    try:
        assert ds["vi_x"].dims == ("k", "scheme", "step") and list(ds.scheme.values) == [
            "variational",
            "euler",
            "rk4",
            "del",
        ]
        np.testing.assert_allclose(ds["time"].values, 0.5 * np.arange(401))
        for j, k in enumerate([0.5, 1.0, 2.0]):
            p = oscillator.OscillatorParams(k=k)
            direct = np.asarray(sch.oscillator_vi(0.0, 0.5, 0.5, 400, p))
            np.testing.assert_allclose(ds["vi_x"].values[j, 0], direct, rtol=1e-14, atol=1e-14)
            # the general DEL stepper on (1.21) is (1.23)
            np.testing.assert_allclose(ds["vi_x"].values[j, 3], direct, rtol=1e-10, atol=1e-10)
            w2h2 = k * 0.25
            e_euler = ds["vi_energy"].values[j, 1]
            np.testing.assert_allclose(
                e_euler[1:] / e_euler[:-1], 1 + w2h2, rtol=1e-12
            )  # (1 + w^2 h^2)
            e_rk4 = ds["vi_energy"].values[j, 2]
            wh = np.sqrt(w2h2)
            np.testing.assert_allclose(
                e_rk4[1:] / e_rk4[:-1], 1 - wh**6 / 72 + wh**8 / 576, rtol=1e-12
            )
        assert (ds["vi_status"].values == 0).all()
    finally:
        ds.close()


def test_circle_file_matches_the_polar_scheme_and_keeps_the_constraint(tmp_path):
    ds = _run(
        tmp_path,
        "model: circle\nparams: {L: 1.0}\n"
        "integrate: {h: 0.5, steps: 2000, theta0: 0.0, omega0: 0.8, schemes: [polar, del, euler, rk4],"
        " save_every: 10}\n",
    )
    try:
        p = circle.CircleParams(L=1.0)
        theta = np.asarray(sch.polar_vi(0.0, 0.4, 0.5, 2000, p).theta)[::10]
        np.testing.assert_allclose(ds["vi_x"].values[0], np.cos(theta), rtol=0, atol=1e-14)
        np.testing.assert_allclose(ds["vi_y"].values[0], np.sin(theta), rtol=0, atol=1e-14)
        np.testing.assert_allclose(
            ds["vi_x"].values[1], np.cos(theta), rtol=0, atol=1e-9
        )  # del = polar
        assert np.abs(ds["vi_constraint"].values[:2]).max() < 1e-12
        assert (
            np.nanmax(np.abs(ds["vi_constraint"].values[2])) > 1e-2
        )  # explicit Euler leaves the circle
        assert ds.sizes["step"] == 201
        assert ds["vi_status"].values[0] == 0
    finally:
        ds.close()


def test_explicit_euler_blow_up_is_a_status_not_an_exception(tmp_path):
    ds = _run(tmp_path, "model: circle\nintegrate: {h: 0.5, steps: 60, schemes: [euler, polar]}\n")
    try:
        assert list(ds["vi_status"].values) == [
            2,
            0,
        ]  # Euler: non-finite within ~14 steps (NOTES.md)
    finally:
        ds.close()


@pytest.mark.parametrize(
    "text,needle",
    [
        (
            "model: oscillator\nintegrate: {h: 0.5, steps: 10, schemes: [leapfrog]}\n",
            "unknown scheme 'leapfrog'",
        ),
        ("model: oscillator\nintegrate: {h: 0.5, steps: 10, save_every: 3}\n", "must divide steps"),
        (
            "model: circle\nintegrate: {h: 0.5, steps: 10, x0: 1.0}\n",
            "not an initial condition of circle",
        ),
        (
            "model: oscillator\nintegrate: {h: -0.5, steps: 10}\n",
            "integrate.h: expected a number > 0",
        ),
        ("model: oscillator\nintegrate: {steps: 10}\n", "missing key 'h'"),
        ("model: oscillator\ncompute: [equilibria]\n", "unknown kind 'equilibria' for oscillator"),
        (
            "model: oscillator\nparams: {m: 0}\nintegrate: {h: 0.5, steps: 10}\n",
            "params.m: m (mass, kg) must be > 0",
        ),
        (
            "model: circle\ngrid: {L: {values: [0, .inf]}}\nintegrate: {h: 0.5, steps: 10}\n",
            "grid.L",
        ),
        (
            "model: tube3\ngrid: {u0: {values: [0.5]}}\nintegrate: {h: 0.5, steps: 10}\n",
            "an integrate block is for the models oscillator and circle",
        ),
        ("model: oscillator\n", "add an integrate: block"),
    ],
)
def test_bad_vi_configs(text, needle):
    with pytest.raises(ConfigError, match=re.escape(needle)):
        parse_config(text)
