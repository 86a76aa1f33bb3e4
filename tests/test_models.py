"""Conformance of every registered model to the interface (like diffrax's tests over all solvers), the
package's layering, and the Duffing model against its closed-form fold."""

from __future__ import annotations

import ast
import pathlib

import h5py
import numpy as np
import pytest

from hosejax.model import GroupKernel
from hosejax.models import MODELS
from hosejax.sweep import tasks
from hosejax.sweep.config import parse_config
from hosejax.sweep.runner import run_sweep
from hosejax.sweep.tasks import layout

ROOT = pathlib.Path(__file__).resolve().parents[1] / "hosejax"
SWEEPABLE = [m for m in MODELS.values() if m.example]


@pytest.mark.parametrize("model", SWEEPABLE, ids=lambda m: m.name)
def test_declared_variables_equal_what_the_kernels_return(model, tmp_path, monkeypatch):
    """A sweep of the model's example, in small chunks: every group's kernel returns exactly its
    declared variables, is traced once for all its chunks, and the file holds every variable with
    the declared dims and dtype."""
    cfg = parse_config(model.example + "chunk: 1\n", source=f"{model.name}.yaml")
    traced, returned = {}, {}
    real = tasks.group_kernel

    def counting(cfg, group, task=0):
        gk = real(cfg, group, task)
        key = (group.name, task if group.varying else None)

        def fn(*args):
            traced[key] = traced.get(key, 0) + 1
            out = gk.fn(*args)
            returned[group.name] = set(out)
            return out

        return GroupKernel(fn, gk.statics, gk.inputs)

    monkeypatch.setattr(tasks, "group_kernel", counting)
    assert run_sweep(cfg, tmp_path / "r.h5").status == "complete"
    lay = layout(cfg)
    assert traced and all(n == 1 for n in traced.values()), traced
    assert any(g.n_tasks >= 2 for g in lay.groups), "the example should give several chunks"
    with h5py.File(tmp_path / "r.h5") as f:
        for group in lay.groups:
            assert returned[group.name] == {v.name for v in group.variables}
            for v in group.variables:
                d = f[v.name]
                dims = [s[0].name.lstrip("/") for s in d.dims]
                assert dims == [*group.base_dims, *v.dims], v.name
                assert d.dtype == v.dtype, v.name
                assert d.shape == tuple(len(f[n]) for n in dims), v.name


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
            "limits",
            "locking",
            "progress",
            "overrides",
        ),
    ),
    ("models", ("models",)),
    ("engine", ("sweep", "inverse", "camera", "koopman")),
    ("plots", ("plots",)),
    ("cli", ("cli", "api", "reference", "__init__", "__main__")),  # the public face and the docs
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


def test_the_engine_cli_fit_store_and_plots_reach_models_only_through_the_registry():
    """Outside `hosejax/models/` a model is reached through `hosejax.models.MODELS`, never by
    importing its folder (the package's own `__init__`, its public face, re-exports `Tube3Params`)."""
    folders = {p.name for p in (ROOT / "models").iterdir() if (p / "__init__.py").exists()}
    bad = []
    for path in ROOT.rglob("*.py"):
        rel = path.relative_to(ROOT)
        if rel.parts[0] == "models" or str(rel) == "__init__.py":
            continue
        for imported in _imports(path):
            parts = imported.split(".")
            if parts[:2] == ["hosejax", "models"] and len(parts) > 2 and parts[2] in folders:
                bad.append(f"{rel} imports {imported}")
    assert not bad, bad


def test_duffing_loses_stability_exactly_where_the_damping_vanishes():
    """Routh-Hurwitz: the stable foci change stability at delta = 0 (r = ±i sqrt(a + 3bx²))."""
    model = MODELS["duffing"]
    events = model.scan(model.params({"F": 0.3}), "delta", 0.0, 1.0, 11, {})
    changes = [e for e in events if e.type == "stability_change"]
    assert {e.branch for e in changes} == {0, 2} and all(e.stable_after for e in changes)
    assert all(abs(e.value) < 1e-12 for e in changes)
