"""Inverse problems: implicit derivatives of equilibria, folds and thresholds against finite
differences; `hosejax fit` reaching a fold target (confirmed by `hosejax scan`), recovering known
parameters from synthetic data, saying when a target is infeasible; config errors."""

import json
import textwrap
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import yaml

from hosejax.cli import main
from hosejax.inverse import solve as S
from hosejax.models import MODELS
from hosejax.models.mpoint import events as mpoint_events
from hosejax.models.mpoint.equations import MPoint
from hosejax.models.tube3.events import scan
from hosejax.models.tube3.params import Tube3Params
from hosejax.numerics.roots import Search

P = Tube3Params(rho=11.0, xi=1.0)
TUBE3 = S.Physics.of(MODELS["tube3"].residual({}))
FD_STEP = 1e-5
#: the m-point tube of the tests below (n = 3), its equilibrium search, and the samples of the fits'
#: event scans: tests that use these share their compiled programs with the fits' own
MPOINT_OPTIONS = {"n_segments": 3, "mu_closure": "uniform"}
MPOINT_SEARCH = Search(starts=64)
MPOINT_SAMPLES = MODELS["mpoint"].scan_samples


def _central(f, v, h=FD_STEP):
    return (f(v + h) - f(v - h)) / (2 * h)


def _value_grad_and_central(f, v, has_aux=False):
    """f(v), the derivative of its value by reverse mode, and the derivative's central difference, all
    from one compiled program (jit of value_and_grad; its values at v ± h give the difference). With
    `has_aux`, f returns (value, aux), as does the first result."""
    value_and_grad = jax.jit(jax.value_and_grad(f, has_aux=has_aux))

    def value(w):
        out = value_and_grad(w)[0]
        return out[0] if has_aux else out

    out, g = value_and_grad(v)
    return out, g, _central(value, v)


def _fold_start(p, lo=0.01, hi=2.0):
    e = next(e for e in scan(p, "u0", lo, hi) if e.type == "fold")
    return e.value, e.x


def test_gradients_are_implicit_not_unrolled():
    # Newton runs in a lax.while_loop, which reverse mode cannot differentiate: a gradient exists
    # only because custom_root supplies it from the implicit function theorem
    jaxpr = jax.make_jaxpr(lambda xi: S.equilibrium(TUBE3, S.at(P, xi=xi), jnp.array([7.0]))[0])(
        1.0
    )
    assert "while" in str(jaxpr)
    g = jax.jit(jax.grad(lambda xi: S.equilibrium(TUBE3, S.at(P, xi=xi), jnp.array([7.0]))[0][0]))(
        1.0
    )
    assert np.isfinite(g) and g != 0


@pytest.mark.parametrize("name", ["xi", "rho", "u0"])
def test_equilibrium_derivative_equals_finite_differences(name):
    x0 = float(MODELS["tube3"].equilibria(P)[1, 0])  # the upper nonzero branch

    def x_of(v):
        return S.equilibrium(TUBE3, S.at(P, **{name: v}), jnp.array([x0]))[0][0]

    _, g, fd = _value_grad_and_central(x_of, float(getattr(P, name)))
    np.testing.assert_allclose(g, fd, rtol=1e-6)


@pytest.mark.parametrize("name", ["xi", "rho", "beta"])
def test_fold_location_derivative_equals_finite_differences(name):
    a0, x0 = _fold_start(P)

    def fold_of(v):
        return S.fold(TUBE3, S.at(P, **{name: v}), "u0", jnp.array([x0]), jnp.array([1.0]), a0)[0]

    a, g, fd = _value_grad_and_central(fold_of, float(getattr(P, name)))
    assert abs(float(a) - a0) < 1e-12  # the fold the scan found
    np.testing.assert_allclose(g, fd, rtol=1e-6)


def test_threshold_of_the_straight_tube_derivative_equals_finite_differences():
    e = next(e for e in scan(P, "u0", 0.01, 2.0) if e.type == "stability_change" and e.branch == 0)

    def thr(xi):
        return S.threshold(TUBE3, S.at(P, xi=xi), "u0", jnp.zeros(1), e.value, trivial=True)[0]

    a, g, fd = _value_grad_and_central(thr, 1.0)
    assert abs(float(a) - e.value) < 1e-12
    np.testing.assert_allclose(g, fd, rtol=1e-6)


def test_mpoint_fold_and_hopf_derivatives_equal_finite_differences():
    # the scan has the structure, axis, search and sample count of the m-point fits' own event scans
    # (test_mpoint_fold_target), so its compiled programs serve that fit too
    phys = S.Physics.of(MODELS["mpoint"].residual(MPOINT_OPTIONS))
    events = mpoint_events.scan(MPoint(3), P, "u0", 0.15, 0.25, MPOINT_SAMPLES, MPOINT_SEARCH)
    fold = next(e for e in events if e.type == "fold" and e.bracket is None)
    hopf = next(e for e in events if e.kind == "hopf" and e.bracket is None)
    x0 = jnp.asarray(fold.x)
    J = jax.jit(jax.jacfwd(phys.steady))(x0, S.at(P, u0=fold.value))
    v0 = jnp.asarray(np.linalg.svd(np.asarray(J))[2][-1])

    def fold_of(xi):
        return S.fold(phys, S.at(P, xi=xi), "u0", x0, v0, fold.value)[0], None

    def hopf_of(xi):  # the threshold, and |Im λ₁| there
        a, _, omega, _ = S.threshold(phys, S.at(P, xi=xi), "u0", jnp.asarray(hopf.x), hopf.value)
        return a, omega

    for f, e in ((fold_of, fold), (hopf_of, hopf)):
        (value, aux), g, fd = _value_grad_and_central(f, 1.0, has_aux=True)
        assert abs(float(value) - e.value) < 1e-8
        np.testing.assert_allclose(g, fd, rtol=1e-6)
    # the last is the Hopf point, at P (xi = 1): a purely imaginary pair there, |Im λ₁| = aux > 0
    assert float(aux) > 0.1


# ---- hosejax fit --------------------------------------------------------------------------------

FOLD = """\
name: fold_at_half
model: tube3
params: {{rho: 11.0}}
free:
  xi: {{init: 1.0, min: 0.1, max: {xi_max}}}
target_fold: {{axis: u0, value: 0.5}}
optimizer: {{name: adam, learning_rate: 0.05, steps: 500}}
output: {out}
"""


def _write(tmp_path, text, name="fit.yaml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def test_fold_target_is_reached_and_confirmed_by_scan(tmp_path, capsys):
    out = tmp_path / "out.yaml"
    cfg = _write(tmp_path, FOLD.format(xi_max=10.0, out=out))
    assert main(["fit", str(cfg), "--quiet"]) == 0
    assert "fit converged" in capsys.readouterr().out
    record = yaml.safe_load(out.read_text())
    assert record["status"] == "converged" and record["hosejax_kind"] == "fit"
    xi = record["fitted"]["xi"]
    assert 0.1 < xi < 10.0
    assert abs(record["targets"][0]["achieved"] - 0.5) <= 1e-8
    assert record["loss_history"][0] > record["loss_history"][-1]
    # confirmed independently: the scan's fold (discriminant bisection) at the fitted xi
    assert main(["scan", "--axis", "u0", "--from", "0.2", "--to", "1.0", "--xi", repr(xi),
                 "--rho", "11", "--json"]) == 0  # fmt: skip
    events = json.loads(capsys.readouterr().out)["events"]
    folds = [e["value"] for e in events if e["type"] == "fold"]
    assert len(folds) == 1 and abs(folds[0] - 0.5) <= 1e-8
    # the output is refused as an overwrite, and plotted
    assert main(["fit", str(cfg), "--quiet"]) == 2
    assert main(["plot", str(out)]) == 0
    assert (tmp_path / "out_loss.png").exists()


def test_infeasible_target_ends_with_a_clear_message(tmp_path, capsys):
    out = tmp_path / "inf.yaml"
    cfg = _write(tmp_path, FOLD.format(xi_max=2.0, out=out))
    assert main(["fit", str(cfg), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "infeasible" in err and "no xi in [0.1, 2.0] reaches the target" in err
    assert "xi at its bound 2" in err
    record = yaml.safe_load(out.read_text())
    assert record["status"] == "infeasible"
    assert abs(record["targets"][0]["achieved"] - 0.5) > 1e-3


def _synthetic(path, xi, rho, noise=0.0, seed=0):
    rng = np.random.default_rng(seed)
    lines = ["u0,x" + (",sigma" if noise else "")]
    for u in np.linspace(0.35, 1.0, 12).tolist():
        x = float(MODELS["tube3"].equilibria(Tube3Params(u0=u, xi=xi, rho=rho))[1, 0])
        if noise:
            lines.append(f"{u!r},{x + noise * rng.standard_normal()!r},{noise!r}")
        else:
            lines.append(f"{u!r},{x!r}")
    path.write_text("\n".join(lines) + "\n")


DATA = """\
model: tube3
params: {{rho: 9.0}}
free:
{free}
data: {data}
optimizer: {{name: adam, learning_rate: 0.05, steps: 300}}
output: {out}
"""


def test_noise_free_data_recover_the_parameters(tmp_path):
    _synthetic(tmp_path / "d.csv", xi=2.0, rho=9.0)
    free = "  xi: {init: 1.0, min: 0.1, max: 10.0}\n  rho: {init: 11.0, min: 1.0, max: 30.0}"
    out = tmp_path / "d_out.yaml"
    # rho is free here, so it is not also fixed (a parameter in both is refused)
    text = DATA.replace("params: {{rho: 9.0}}\n", "").format(free=free, data="d.csv", out=out)
    cfg = _write(tmp_path, text)
    assert main(["fit", str(cfg), "--quiet"]) == 0
    record = yaml.safe_load(out.read_text())
    np.testing.assert_allclose(record["fitted"]["xi"], 2.0, rtol=1e-6)
    np.testing.assert_allclose(record["fitted"]["rho"], 9.0, rtol=1e-6)
    assert record["data"]["branch"] == [1] * 12 and record["data"]["still_nearest"]
    assert main(["plot", str(out)]) == 0
    assert (tmp_path / "d_out_data.png").exists()


@pytest.mark.parametrize("seed", [0, 1])
def test_noisy_data_fit_lies_within_its_reported_uncertainty(tmp_path, seed):
    _synthetic(tmp_path / "n.csv", xi=2.0, rho=9.0, noise=0.02, seed=seed)
    out = tmp_path / "n_out.yaml"
    cfg = _write(
        tmp_path, DATA.format(free="  xi: {init: 1.0, min: 0.1, max: 10.0}", data="n.csv", out=out)
    )
    assert main(["fit", str(cfg), "--quiet"]) == 0
    record = yaml.safe_load(out.read_text())
    sigma = record["uncertainty"]["xi"]
    assert 0 < sigma < 0.5  # informative
    assert abs(record["fitted"]["xi"] - 2.0) <= 3 * sigma
    # the Gauss-Newton standard error equals first-order error propagation: 1/sqrt(sum (dx/dxi / s)^2)
    xi_fit = record["fitted"]["xi"]
    slopes = []
    for u, x in zip(np.linspace(0.35, 1.0, 12), record["data"]["fitted_positions"], strict=True):
        slopes.append(_central(lambda v, u=u, x=x: _x_at_rho9(u, v, jnp.array(x)), xi_fit, 1e-6))
    np.testing.assert_allclose(sigma, 0.02 / np.sqrt(np.sum(np.square(slopes))), rtol=1e-4)


@jax.jit
def _x_at_rho9(u, xi, x0):
    """The tube3 equilibrium near x0 at (u0, xi), rho = 9 (compiled once, for every row and seed)."""
    return S.equilibrium(TUBE3, S.at(Tube3Params(rho=9.0), u0=u, xi=xi), x0)[0][0]


def test_mpoint_fold_target(tmp_path):
    out = tmp_path / "m.yaml"
    cfg = _write(
        tmp_path,
        f"""\
        model: mpoint
        n_segments: 3
        free:
          xi: {{init: 1.0, min: 0.1, max: 10.0}}
        target_fold: {{axis: u0, value: 0.35, range: [0.2, 0.5]}}
        optimizer: {{name: lbfgs, steps: 30}}
        search: {{starts: 64}}
        output: {out}
        """,
    )
    assert main(["fit", str(cfg), "--quiet"]) == 0
    record = yaml.safe_load(out.read_text())
    assert abs(record["targets"][0]["achieved"] - 0.35) <= 1e-8
    # the fold is a double root of the m-point statics there: the Jacobian is singular
    p = Tube3Params(u0=0.35, xi=record["fitted"]["xi"])
    phys = S.Physics.of(MODELS["mpoint"].residual({"n_segments": 3, "mu_closure": "uniform"}))
    x = jnp.asarray(record["targets"][0]["x"])
    assert np.max(np.abs(phys.steady(x, p))) < 1e-9
    sv = np.linalg.svd(np.asarray(jax.jacfwd(lambda y: phys.steady(y, p))(x)), compute_uv=False)
    assert sv[-1] < 1e-8 * sv[0]


@pytest.mark.parametrize(
    "body, needle",
    [
        ("model: tube3\nfree: {xi: {init: 1}}\ntarget_fold: {axis: u0, value: 0.5}\nfoo: 1\n",
         "foo: unknown key"),
        ("model: tube3\nfree: {gamma: {init: 1}}\ntarget_fold: {axis: u0, value: 0.5}\n",
         "free.gamma: not a parameter of tube3"),
        ("model: tube3\nfree: {xi: {init: 20, min: 0.1, max: 10}}\ntarget_fold: {axis: u0, value: 0.5}\n",
         "must lie strictly inside (min, max)"),
        ("model: tube3\nfree: {xi: {init: 1}}\n", "give target_fold, target_stability or data"),
        ("model: tube3\nfree: {xi: {init: 1}}\ndata: nowhere.csv\n", "nowhere.csv: no such file"),
        ("model: tube3\nfree: {xi: {init: 1}}\ntarget_fold: {axis: xi, value: 0.5}\n",
         "xi is also a free parameter"),
        ("model: tube3\nfree: {xi: {init: 1}}\ntarget_fold: {axis: u0, value: 0.5}\n"
         "optimizer: {name: newton}\n", "optimizer.name: expected one of adam"),
        ("model: tube3\nfree: {xi: {init: 1, min: 0.1, max: 10}}\n"
         "target_fold: {axis: u0, value: 0.5, range: [3, 4]}\n", "no fold along u0 in [3, 4]"),
    ],
)  # fmt: skip
def test_bad_fit_configs_exit_2_with_one_line(tmp_path, capsys, body, needle):
    cfg = _write(tmp_path, body + f"output: {tmp_path / 'o.yaml'}\n")
    assert main(["fit", str(cfg), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1
    assert not (tmp_path / "o.yaml").exists()


def test_bad_data_files_are_named(tmp_path, capsys):
    (tmp_path / "bad.csv").write_text("u0,y\n0.5,1.0\n")
    cfg = _write(tmp_path, "model: tube3\nfree: {xi: {init: 1}}\ndata: bad.csv\n")
    assert main(["fit", str(cfg), "--quiet"]) == 2
    assert "missing position column(s) x" in capsys.readouterr().err
    (tmp_path / "bad.csv").write_text("u0,x\n0.5,abc\n")
    assert main(["fit", str(cfg), "--quiet"]) == 2
    assert "bad.csv:2: x: not a number: 'abc'" in capsys.readouterr().err


@pytest.mark.parametrize(
    "config",
    sorted((Path(__file__).parent.parent / "configs").glob("fit_*.yaml")),
    ids=lambda p: p.stem,
)
def test_shipped_fit_configs_converge(config, tmp_path):
    out = tmp_path / "out.yaml"
    assert main(["fit", str(config), "--out", str(out), "--quiet"]) == 0
    record = yaml.safe_load(out.read_text())
    assert record["status"] == "converged"
    if "uncertainty" in record:  # the synthetic measurement was made at xi = 2
        assert abs(record["fitted"]["xi"] - 2.0) <= 3 * record["uncertainty"]["xi"]


def test_stability_target_of_the_straight_tube_confirmed_by_scan(tmp_path, capsys):
    out = tmp_path / "s.yaml"
    cfg = _write(
        tmp_path,
        f"""\
        model: tube3
        params: {{rho: 11.0}}
        free:
          xi: {{init: 1.0, min: 0.1, max: 10.0}}
        target_stability: {{axis: u0, value: 0.2}}
        output: {out}
        """,
    )
    assert main(["fit", str(cfg), "--quiet"]) == 0
    xi = yaml.safe_load(out.read_text())["fitted"]["xi"]
    capsys.readouterr()
    assert main(["scan", "--axis", "u0", "--from", "0.05", "--to", "0.6", "--xi", repr(xi),
                 "--rho", "11", "--json"]) == 0  # fmt: skip
    events = json.loads(capsys.readouterr().out)["events"]
    zero = [e["value"] for e in events if e["type"] == "stability_change" and e["branch"] == 0]
    assert len(zero) == 1 and abs(zero[0] - 0.2) <= 1e-8


def test_mpoint_data_fit_recovers_the_stiffness(tmp_path):
    # the measurement: the equilibrium with the largest x1 among all the search finds at xi = 2 (the
    # model's equilibrium search, the one the fit assigns rows with: compiled once for both)
    options = {**MPOINT_OPTIONS, "search": MPOINT_SEARCH}
    lines = ["u0,x1,x2"]
    for u in np.linspace(0.5, 1.0, 6).tolist():
        x = MODELS["mpoint"].equilibria(Tube3Params(u0=u, xi=2.0), options)
        k = int(np.nanargmax(np.where(np.isfinite(x[:, 0]), x[:, 0], -np.inf)))  # largest x1
        lines.append(f"{u!r},{float(x[k, 0])!r},{float(x[k, 1])!r}")
    (tmp_path / "m.csv").write_text("\n".join(lines) + "\n")
    out = tmp_path / "m_out.yaml"
    cfg = _write(
        tmp_path,
        f"""\
        model: mpoint
        n_segments: 3
        free:
          xi: {{init: 1.5, min: 0.1, max: 10.0}}
        data: m.csv
        search: {{starts: 64}}
        optimizer: {{name: adam, steps: 100}}
        output: {out}
        """,
    )
    assert main(["fit", str(cfg), "--quiet"]) == 0
    record = yaml.safe_load(out.read_text())
    np.testing.assert_allclose(record["fitted"]["xi"], 2.0, rtol=1e-6)
    assert np.asarray(record["data"]["fitted_positions"]).shape == (6, 2)
    assert main(["plot", str(out)]) == 0
