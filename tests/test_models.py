"""Conformance of every registered model to the interface (like diffrax's tests over all solvers), the
package's layering, and the Duffing model against its closed-form fold."""

from __future__ import annotations

import ast
import pathlib

import h5py
import jax
import numpy as np
import pytest

from hosejax.models import MODELS
from hosejax.sweep.config import parse_config
from hosejax.sweep.runner import run_sweep
from hosejax.sweep.tasks import group_kernel, layout

ROOT = pathlib.Path(__file__).resolve().parents[1] / "hosejax"
SWEEPABLE = [m for m in MODELS.values() if m.example]


@pytest.mark.parametrize("model", SWEEPABLE, ids=lambda m: m.name)
def test_declared_variables_equal_what_the_kernels_return(model, tmp_path):
    """Every group's kernel returns exactly its declared variables (names, shapes, dtypes), jits once
    for every chunk, and the run writes them with the declared dims."""
    cfg = parse_config(model.example, source=f"{model.name}.yaml")
    lay = layout(cfg)
    sizes = {c.name: len(c.values) for c in lay.coords}
    for group in lay.groups:
        gk = group_kernel(cfg, group, 0)
        traces = []

        def counted(*args, gk=gk, traces=traces):
            traces.append(1)
            return gk.fn(*args)

        fn = jax.jit(counted)
        for task in range(min(2, group.n_tasks)):
            a, b = group.task_range(task)
            rows = gk.inputs(a, b)
            rows = np.concatenate([rows, np.repeat(rows[-1:], group.per_task - len(rows), 0)])
            out = fn(rows, *gk.statics)
        assert len(traces) == 1, f"{model.name}/{group.name} recompiled across chunks"
        from hosejax.sweep.tasks import assemble

        out = assemble(out)
        assert set(out) == {v.name for v in group.variables}
        for v in group.variables:
            got = np.asarray(out[v.name])
            assert got.dtype == v.dtype, (v.name, got.dtype, v.dtype)
            assert got.shape == (group.per_task, *(sizes[d] for d in v.dims)), v.name
    summary = run_sweep(cfg, tmp_path / "r.h5")
    assert summary.status == "complete"
    with h5py.File(tmp_path / "r.h5") as f:
        for group in lay.groups:
            for v in group.variables:
                dims = [d[0].name.lstrip("/") for d in f[v.name].dims]
                assert dims[len(group.base_dims) :][: len(v.dims)] == list(v.dims)


@pytest.mark.parametrize("model", list(MODELS.values()), ids=lambda m: m.name)
def test_declarations_are_complete(model):
    """Every parameter has a default inside its range; every compute kind with variables declares
    long names; flags are (int, name) pairs; the parameter pytree validates."""
    for name, par in model.parameters.items():
        assert name == par.name and par.description and par.unit
        par.check(par.default)
    model.params({})
    with pytest.raises(ValueError):
        model.params({"no_such_parameter": 1.0})
    for kind, variables in model.variables.items():
        assert kind in model.compute
        for v in variables:
            assert v.long_name and all(isinstance(k, int) for k, _ in v.flags)
    assert set(model.default_compute) <= set(model.compute)


@pytest.mark.parametrize("model", SWEEPABLE, ids=lambda m: m.name)
def test_a_config_round_trips(model):
    """The example config parses, and its stored text parses to the same fingerprint."""
    cfg = parse_config(model.example, source="a.yaml")
    again = parse_config(cfg.source, source="b.yaml")
    assert cfg.fingerprint() == again.fingerprint() and cfg.model == model.name


def test_reference_pages_are_generated_for_every_model():
    from hosejax import reference

    for name in MODELS:
        page = reference.model_reference(name)
        assert name in page and all(p in page for p in MODELS[name].parameters)


# ---- architecture ----------------------------------------------------------------------------------

MODEL_NAMES = tuple(MODELS)


def test_no_model_is_named_outside_its_folder():
    offenders = []
    for path in ROOT.rglob("*.py"):
        rel = path.relative_to(ROOT)
        if rel.parts[0] == "models":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and isinstance(node.value, str):
                if node.value in MODEL_NAMES:
                    offenders.append(f"{rel}:{node.lineno}: {node.value!r}")
    assert not offenders, offenders


def _imports(path: pathlib.Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("hosejax"):
            out.add(node.module)
            out.update(f"{node.module}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.startswith("hosejax"))
    return out


#: layers from the bottom; a module may import its own layer and the ones below
LAYERS = [
    (
        "base",
        (
            "errors",
            "model",
            "spec",
            "settings",
            "numerics",
            "integrate",
            "grid",
            "drawing",
            "h5files",
            "devices",
        ),
    ),
    ("models", ("models",)),
    ("engine", ("sweep", "inverse", "camera", "koopman")),
    ("plots", ("plots",)),
    ("cli", ("cli", "reference", "__init__", "__main__")),  # the package's public face and the docs
]


def _layer(module: str) -> int:
    parts = module.split(".")
    top = parts[1] if len(parts) > 1 else "__init__"
    for i, (_, names) in enumerate(LAYERS):
        if top in names:
            return i
    raise AssertionError(f"{module} is in no layer")


def test_lower_layers_never_import_upper_ones():
    bad = []
    for path in ROOT.rglob("*.py"):
        module = "hosejax." + ".".join(path.relative_to(ROOT).with_suffix("").parts)
        if module.endswith(".__init__"):
            module = module[: -len(".__init__")]
        mine = _layer(module) if module != "hosejax" else len(LAYERS) - 1
        for imported in _imports(path):
            if imported == "hosejax" or imported.split(".")[1] in ("__version__",):
                continue
            try:
                theirs = _layer(imported)
            except AssertionError:
                continue  # a name imported from a package, not a module
            if theirs > mine:
                bad.append(f"{module} imports {imported}")
    assert not bad, bad


# ---- the Duffing oscillator: the "Add a model" example -------------------------------------------


@pytest.mark.parametrize("b, F", [(1.0, 0.3), (2.0, 0.5), (0.5, -0.2)])
def test_duffing_fold_is_the_closed_form(tmp_path, b, F):
    """a* = -3b (F²/4b²)^(1/3), the double root 3F/(2a*), found by a sweep along a."""
    text = (
        f"model: duffing\nparams: {{b: {b}, F: {F}}}\ngrid:\n  a: {{start: -4, stop: 1, num: 12}}\n"
        f"compute: [equilibria, stability, folds]\noutput: {tmp_path / 'd.h5'}\n"
    )
    run_sweep(parse_config(text))
    want = -3 * b * (F**2 / (4 * b**2)) ** (1 / 3)
    with h5py.File(tmp_path / "d.h5") as f:
        assert int(f["fold_a_count"][()]) == 1
        assert abs(f["fold_a"][0] - want) <= 1e-12 * abs(want)
        assert abs(f["fold_a_x"][0] - 3 * F / (2 * want)) <= 1e-9
        # three real equilibria below the fold, one above; stability by Routh-Hurwitz
        a = f["a"][...]
        x = f["x_eq"][...]
        stable = f["stable"][...]
    for i, ai in enumerate(a):
        real = np.isfinite(x[i])
        assert real.sum() == (3 if ai < want else 1)
        for k in np.flatnonzero(real):
            assert stable[i, k] == int(ai + 3 * b * x[i, k] ** 2 > 0)
            assert abs(b * x[i, k] ** 3 + ai * x[i, k] - F) <= 1e-10


def test_duffing_runs_through_point_scan_and_plot(tmp_path, capsys):
    from hosejax.cli import main

    assert main(["point", "--model", "duffing", "--a=-1", "--F", "0.3", "--json"]) == 0
    import json

    rows = json.loads(capsys.readouterr().out)["equilibria"]
    assert len(rows) == 3 and [r["stable"] for r in rows] == [True, False, True]
    assert (
        main(
            [
                "scan",
                "--model",
                "duffing",
                "--axis",
                "a",
                "--from=-2",
                "--to",
                "1",
                "--F",
                "0.3",
                "--json",
            ]
        )
        == 0
    )
    events = json.loads(capsys.readouterr().out)["events"]
    want = -3 * (0.3**2 / 4) ** (1 / 3)
    assert any(e["type"] == "fold" and abs(e["value"] - want) < 1e-12 for e in events)
    config = tmp_path / "d.yaml"
    config.write_text(MODELS["duffing"].example + f"output: {tmp_path / 'd.h5'}\n")
    assert main(["sweep", str(config), "--quiet"]) == 0
    assert main(["plot", str(tmp_path / "d.h5"), "--out", str(tmp_path)]) == 0
    assert list(tmp_path.glob("*.png"))
