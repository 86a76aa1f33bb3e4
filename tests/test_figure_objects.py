"""Figures as objects (issue 16, part 3): every plot function returns its matplotlib `Figure`, only
`hosejax plot` writes files (PNG, PDF or SVG at --dpi), the palette is colour-blind safe, importing
hosejax never changes the matplotlib backend, and the Koopman mode figure draws exactly the modes
that the spectrum marks."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import h5py
import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")  # this test process draws off-screen (importing hosejax does not choose)

import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.colors import to_hex  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from hosejax import drawing  # noqa: E402
from hosejax.cli import main  # noqa: E402

ROOT = Path(__file__).parents[1]


@pytest.fixture(scope="module")
def line_result(tmp_path_factory):
    """A one-axis tube3 sweep with stability and folds (Fig 3.3 on 121 points)."""
    from hosejax.sweep.config import load_config
    from hosejax.sweep.runner import run_sweep

    folder = tmp_path_factory.mktemp("line")
    text = (ROOT / "configs" / "fig3_3.yaml").read_text().replace("num: 1000", "num: 121")
    config = folder / "fig3_3.yaml"
    config.write_text(text + f"\noutput: {folder / 'fig3_3.h5'}\n")
    run_sweep(load_config(config))
    return folder / "fig3_3.h5"


@pytest.fixture(autouse=True)
def _no_figures_left_open():
    yield
    plt.close("all")


def _lines(ax):
    return [line for line in ax.get_lines() if line.get_label() and len(line.get_xdata())]


# ---- the sweep figures as objects -----------------------------------------------------------------


def test_figures_of_a_result_are_named_figures_and_write_nothing(line_result, tmp_path):
    import hosejax.plots
    from hosejax.sweep.results import open_result

    before = sorted(line_result.parent.iterdir())
    with open_result(line_result) as result:
        figs = hosejax.plots.figures(result)
    by_path = hosejax.plots.figures(line_result)  # a path works as well
    assert list(figs) == list(by_path) == ["fig3_3"]
    assert all(isinstance(f, Figure) for f in [*figs.values(), *by_path.values()])
    assert sorted(line_result.parent.iterdir()) == before  # no file written
    fig = figs["fig3_3"]
    eq, stab = fig.axes
    assert eq.get_title() == "equilibria" and "u_0" in eq.get_xlabel()
    assert stab.get_ylabel() == "Re $r$ (both roots)"
    labels = [line.get_label() for line in eq.get_lines()]
    # four branches, each stable and unstable, and the saddle-node markers
    assert len(labels) == 9 and labels[-1] == "saddle-node"
    assert "branch 2, stable" in labels and "branch 3, unstable" in labels
    # two roots per branch on the stability panel, and the zero line
    assert len(stab.get_lines()) == 4 * 2 + 1
    assert "Fig 3.3" in fig._suptitle.get_text()


def test_stable_and_unstable_branches_use_the_palette_and_line_styles(line_result):
    import hosejax.plots

    fig = hosejax.plots.figures(line_result)["fig3_3"]
    eq = fig.axes[0]
    for line in eq.get_lines()[:-1]:
        label = line.get_label()
        branch = int(label.split(",")[0].split()[1])
        assert to_hex(line.get_color()) == to_hex(drawing.color(branch))
        assert line.get_linestyle() == ("-" if label.endswith(", stable") else "--")
    used = {to_hex(line.get_color()) for line in eq.get_lines()[:-1]}
    assert used <= {to_hex(c) for c in drawing.OKABE_ITO.values()}
    assert not used & {to_hex("tab:green"), to_hex("tab:red")}
    # the stable and the unstable branch that meet at the fold: blue and orange
    assert to_hex(drawing.color(2)) == "#0072b2" and to_hex(drawing.color(3)) == "#e69f00"
    fold = eq.get_lines()[-1]
    assert to_hex(fold.get_markeredgecolor()) == to_hex(drawing.FOLD_COLOR)


def test_a_single_panel_figure_draws_on_a_given_ax(line_result):
    from hosejax.plots import lines
    from hosejax.sweep.results import open_result

    fig, ax = plt.subplots()
    with open_result(line_result) as result:
        out = lines.equilibria(result, ax=ax)
        assert out is fig and fig.axes == [ax]
        assert len(ax.get_lines()) == 4 + 1  # one line per branch, the saddle-nodes
        pair = plt.subplots(1, 2)
        assert lines.equilibria(result, with_stability=True, ax=pair[1]) is pair[0]
        with pytest.raises(drawing.PlotError, match="pass two axes"):
            lines.equilibria(result, with_stability=True, ax=ax)


# ---- the files: only the CLI writes them ------------------------------------------------------------


def _png_dpi(path):
    from PIL import Image

    with Image.open(path) as image:
        return image.info["dpi"]


def test_save_figures_writes_the_named_files_at_the_dpi(line_result, tmp_path):
    import hosejax.plots

    paths = hosejax.plots.save_figures(hosejax.plots.figures(line_result), tmp_path, dpi=80)
    assert paths == [tmp_path / "fig3_3.png"]
    assert np.allclose(_png_dpi(paths[0]), 80, atol=0.1)
    assert plt.get_fignums() == []  # saving closes the figures


def test_the_cli_writes_png_at_200_dpi_by_default(line_result, tmp_path, capsys):
    assert main(["plot", str(line_result), "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out.split()
    assert out == [str(tmp_path / "fig3_3.png")]
    assert np.allclose(_png_dpi(out[0]), 200, atol=0.1)
    assert main(["plot", str(line_result), "--out", str(tmp_path), "--dpi", "50"]) == 0
    assert np.allclose(_png_dpi(capsys.readouterr().out.split()[0]), 50, atol=0.1)


@pytest.mark.parametrize("fmt,magic", [("pdf", b"%PDF"), ("svg", b"<svg")])
def test_the_cli_writes_pdf_and_svg(line_result, tmp_path, capsys, fmt, magic):
    assert main(["plot", str(line_result), "--out", str(tmp_path), "--format", fmt]) == 0
    out = capsys.readouterr().out.split()
    assert out == [str(tmp_path / f"fig3_3.{fmt}")]
    assert magic in Path(out[0]).read_bytes()[:2000]
    assert not list(tmp_path.glob("*.png")) and not list(tmp_path.glob(".*"))


@pytest.mark.parametrize(
    "argv,needle",
    [(["--dpi", "5"], "--dpi"), (["--dpi", "5000"], "--dpi"), (["--format", "jpg"], "--format")],
)
def test_the_cli_refuses_a_dpi_or_format_outside_its_range(
    line_result, tmp_path, capsys, argv, needle
):
    code = main(["plot", str(line_result), "--out", str(tmp_path), *argv])
    err = capsys.readouterr().err
    assert code == 2 and needle in err
    assert not list(tmp_path.iterdir())


# ---- the backend --------------------------------------------------------------------------------------


def test_importing_hosejax_leaves_the_backend_unchanged(tmp_path):
    """Every hosejax module imported (and a figure drawn) under MPLBACKEND=svg: still svg."""
    koopman = _koopman_file(tmp_path / "k.h5")
    script = f"""
import importlib, pkgutil, sys
import matplotlib
assert matplotlib.get_backend() == "svg", matplotlib.get_backend()
import hosejax
failed = []
for info in pkgutil.walk_packages(hosejax.__path__, "hosejax."):
    if info.name == "hosejax.__main__":  # runs the CLI
        continue
    try:
        importlib.import_module(info.name)
    except ImportError as err:  # an optional dependency: not the backend's business
        failed.append(f"{{info.name}}: {{err}}")
    assert matplotlib.get_backend() == "svg", (info.name, matplotlib.get_backend())
import hosejax.plots
figs = hosejax.plots.figures({str(koopman)!r})
assert len(figs) == 3, figs
assert matplotlib.get_backend() == "svg", matplotlib.get_backend()
print("ok", len(failed), failed)
"""
    env = {**os.environ, "MPLBACKEND": "svg", "JAX_PLATFORMS": "cpu"}
    done = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.startswith("ok"), done.stdout


# ---- the Koopman figures ---------------------------------------------------------------------------


def _koopman_file(path: Path, nan_leading: bool = False) -> Path:
    """A hand-made koopman.h5: one trial, 9 modes: the mean (λ = 1), three conjugate pairs and a real
    mode; with `nan_leading` the largest mode has no finite frequency (the spectrum cannot mark it)."""
    rng = np.random.default_rng(1)
    angles = np.array([0.0, 0.3, -0.3, 0.7, -0.7, 1.1, -1.1, 0.0, 0.0])
    radii = np.array([1.0, 0.99, 0.99, 0.97, 0.97, 0.95, 0.95, 0.8, 0.5])
    eig = radii * np.exp(1j * angles)
    eig[7] = 0.95  # a real mode that persists over the record (0.95^9 > 1/2): a leading mode
    norms = np.array([50.0, 9.0, 9.0, 7.0, 7.0, 5.0, 5.0, 3.0, 1.0])
    dt = 0.01
    hz = np.abs(np.angle(eig)) / (2 * np.pi * dt)
    if nan_leading:
        hz[1] = hz[2] = np.nan
    npoint, nmode = 12, len(eig)
    mode = rng.normal(size=(1, 2, npoint, nmode)) + 1j * rng.normal(size=(1, 2, npoint, nmode))
    mean_shape = np.zeros((1, 3, npoint))
    mean_shape[0, 2] = np.linspace(0, 100, npoint)
    with h5py.File(path, "w") as f:
        f.attrs["hosejax_kind"] = "koopman"
        f.attrs["dt"] = dt
        f.attrs["units"] = "px"
        f.attrs["method"] = "svd"
        f["eig_re"], f["eig_im"] = eig.real[None], eig.imag[None]
        f["mode_norm"] = norms[None]
        f["frequency"] = hz[None]
        f["amplitude_re"], f["amplitude_im"] = np.ones((1, nmode)), np.zeros((1, nmode))
        f["mode_re"], f["mode_im"] = mode.real, mode.imag
        f["mean_shape"] = mean_shape
        f["mean_mode"] = np.array([0])
    return path


def _marked(ax, prefix="mode "):
    return [
        int(line.get_label().split()[1].rstrip(":"))
        for line in ax.get_lines()
        if line.get_label().startswith(prefix)
    ]


@pytest.mark.parametrize("nan_leading", [False, True])
def test_the_mode_figure_draws_the_modes_the_spectrum_marks(tmp_path, nan_leading):
    import hosejax.plots
    from hosejax.plots import koopman

    path = _koopman_file(tmp_path / "k.h5", nan_leading)
    figs = hosejax.plots.figures(path)
    assert list(figs) == ["k_eigenvalues", "k_modes", "k_spectrum"]
    assert not list(tmp_path.glob("*.png"))
    spectrum = _marked(figs["k_spectrum"].axes[0])
    modes_ax = figs["k_modes"].axes[0]
    assert modes_ax.name == "3d"
    drawn = _marked(modes_ax)
    eigenvalues = _marked(figs["k_eigenvalues"].axes[0])
    assert drawn == spectrum == eigenvalues
    assert len(modes_ax.get_lines()) == len(drawn) + 1  # and the rest line, nothing else
    expected = [3, 5, 7] if nan_leading else [1, 3, 5, 7]  # one of each pair, never the mean
    assert drawn == expected
    with h5py.File(path) as f:
        marked = koopman.marked_modes(
            f["eig_re"][0] + 1j * f["eig_im"][0], f["mode_norm"][0], f["frequency"][0], 0
        )
    assert marked == expected
    colours = [to_hex(line.get_color()) for line in modes_ax.get_lines()[: len(drawn)]]
    assert colours == [to_hex(c) for c in koopman.LEADING_COLORS[: len(drawn)]]


def test_the_koopman_cli_writes_three_figures(tmp_path, capsys):
    path = _koopman_file(tmp_path / "k.h5")
    assert main(["plot", str(path), "--format", "svg"]) == 0
    out = capsys.readouterr().out.split()
    assert [Path(p).name for p in out] == ["k_eigenvalues.svg", "k_modes.svg", "k_spectrum.svg"]
    assert all(Path(p).stat().st_size > 5_000 for p in out)


# ---- a model's own figures ---------------------------------------------------------------------------


def test_a_models_own_figure_is_an_object(tmp_path):
    """The §1 schemes (`Model.plot` of the circle): `{name: Figure}`, the two panels, one line per
    scheme in the Okabe-Ito colours."""
    import hosejax.plots
    from hosejax.models.vi.plots import SCHEME_COLORS
    from hosejax.sweep.config import load_config
    from hosejax.sweep.runner import run_sweep

    text = (ROOT / "configs" / "fig1_6.yaml").read_text()
    config = tmp_path / "fig1_6.yaml"
    config.write_text(text.split("\noutput:")[0] + f"\noutput: {tmp_path / 'fig1_6.h5'}\n")
    run_sweep(load_config(config))
    figs = hosejax.plots.figures(tmp_path / "fig1_6.h5")
    assert list(figs) == ["fig1_6"] and isinstance(figs["fig1_6"], Figure)
    assert not list(tmp_path.glob("*.png"))
    trajectory, energy = figs["fig1_6"].axes
    assert trajectory.get_title() == "path in the plane" and energy.get_title() == "energy"
    colours = {to_hex(line.get_color()) for line in trajectory.get_lines()[1:]}
    assert colours and colours <= {to_hex(c) for c in SCHEME_COLORS.values()}
    assert colours <= {to_hex(c) for c in drawing.OKABE_ITO.values()}
