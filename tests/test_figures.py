"""The shipped configs parse, and every figure kind draws (on reduced grids)."""

import re
from pathlib import Path

import numpy as np
import pytest

from hosejax.cli import main
from hosejax.plots import PlotError
from hosejax.sweep.config import load_config

CONFIGS = sorted(  # the sweep configs (the fit configs are run in test_fit.py)
    p
    for p in (Path(__file__).parent.parent / "configs").glob("*.yaml")
    if not p.name.startswith("fit_")
)


def test_every_thesis_figure_has_a_config():
    names = {p.stem for p in CONFIGS}
    assert {f"fig3_{k}" for k in range(1, 10)} | {f"fig1_{k}" for k in range(1, 7)} | {
        "surface4d"
    } <= names


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.stem)
def test_config_runs_and_plots_on_a_reduced_grid(path, tmp_path, capsys):
    cfg = load_config(path)
    if cfg.model == "tube3" and cfg.trajectories is None:
        assert cfg.size >= (32**4 if cfg.name == "surface4d" else 1000)
    # at most 9 values an axis (a smaller grid stays as it is)
    small = re.sub(r"num: (\d+)", lambda m: f"num: {min(int(m.group(1)), 9)}", path.read_text())
    small = re.sub(r"n_segments: \[.*\]", "n_segments: [2, 3]", small)  # the m-point study
    small = re.sub(r"starts: \d+", "starts: 32", small)
    # the pipes: a coarser search for crossings (40 samples), and the nonlinear runs to t1 = 30 (not
    # 300) at the config's 10 samples per time unit: a tenth of the adaptive steps
    small = re.sub(r"(critical_flow: \{u_max: \d+, samples: )\d+", r"\g<1>40", small)
    small = re.sub(
        r"limit_cycle: \{t1: \d+, samples: \d+\}", "limit_cycle: {t1: 30, samples: 301}", small
    )
    small = re.sub(r"\noutput:.*", "", small) + f"\noutput: {tmp_path / cfg.name}.h5\n"
    reduced = tmp_path / path.name
    reduced.write_text(small)
    assert main(["sweep", str(reduced), "--quiet"]) == 0
    if (
        cfg.settings.get("study") == "refinement"
    ):  # the m-point study: its x = 0 thresholds (README, §4 findings)
        import h5py

        with h5py.File(tmp_path / f"{cfg.name}.h5") as f:
            threshold = f["x0_threshold"][
                ...
            ]  # (n_segments [2, 3], scaling [fixed_h, fixed_length])
        transcritical = 0.1213828827  # the tube3 value, `hosejax scan`
        np.testing.assert_allclose(threshold[:, 0], transcritical, atol=1e-9)  # any n at fixed h
        assert abs(threshold[0, 1] - transcritical) < 1e-9  # n = 2 is n_0
        assert (
            threshold[1, 1] > transcritical + 5e-4
        )  # shorter segments at fixed L: a later threshold
    assert main(["plot", str(tmp_path / f"{cfg.name}.h5"), "--out", str(tmp_path)]) == 0
    pngs = [Path(line) for line in capsys.readouterr().out.split() if line.endswith(".png")]
    assert pngs and all(p.exists() and p.stat().st_size > 10_000 for p in pngs)
    from hosejax.plots.gallery import ENTRIES

    assert {p.name for p in pngs} <= {e.path for e in ENTRIES}  # the docs' gallery shows each
    import matplotlib.image as mpimg

    image = mpimg.imread(pngs[0])
    assert image.shape[0] > 300 and np.std(image) > 0.01  # not blank


def test_plot_branches_out_of_range_is_an_error(tmp_path):
    from hosejax.plots import plot_result
    from hosejax.sweep.results import open_result
    from hosejax.sweep.runner import run_sweep

    path = tmp_path / "b.yaml"
    path.write_text(
        "model: tube3\ngrid:\n  u0: {start: 0.1, stop: 1, num: 5}\n  xi: {start: 1, stop: 2, num: 4}\n"
        f"compute: [equilibria, stability]\nplot: {{branches: [7]}}\noutput: {tmp_path / 'b.h5'}\n"
    )
    run_sweep(load_config(path))
    with open_result(tmp_path / "b.h5") as r, pytest.raises(PlotError, match="plot.branches has 7"):
        plot_result(r, tmp_path)
