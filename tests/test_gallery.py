"""The docs' gallery: every figure the shipped configs, the fits and the Koopman analyses draw has an
entry (what it shows, which thesis figure), and the docs hook puts the figures of a `make run` into
the site and lists the ones not drawn yet."""

from __future__ import annotations

import importlib.util
import types
from pathlib import Path

import pytest

from hosejax.plots import gallery

ROOT = Path(__file__).resolve().parents[1]


def _hooks():
    spec = importlib.util.spec_from_file_location("docs_hooks", ROOT / "docs" / "hooks.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_entry_says_what_it_shows_and_which_figure_it_stands_for():
    paths = [e.path for e in gallery.ENTRIES]
    assert len(paths) == len(set(paths))
    for e in gallery.ENTRIES:
        assert e.path.endswith(".png") and e.sentence.endswith(".") and len(e.sentence) > 40
        assert e.thesis.startswith(("Fig ", "beyond"))


def test_the_makefile_draws_what_the_gallery_lists():
    """Each shipped sweep config (make run runs them all) is in the gallery under its name, the fits'
    records under theirs, and the §5 folders of make run too."""
    makefile = (ROOT / "Makefile").read_text()
    stems = {Path(e.path).stem for e in gallery.ENTRIES}
    for config in sorted((ROOT / "configs").glob("*.yaml")):
        if config.stem.startswith("fit_"):
            continue
        assert any(s == config.stem or s.startswith(config.stem + "_") for s in stems), config.stem
    assert {"fold_at_half_loss", "fit_equilibria_loss", "fit_equilibria_data"} <= stems
    for folder in ("synthetic", "flapping"):
        assert f"sweeps/{folder}" in makefile
        assert {f"{folder}/koopman_{k}.png" for k in ("eigenvalues", "modes", "spectrum")} <= {
            e.path for e in gallery.ENTRIES
        }


def test_the_page_shows_the_figures_present_and_names_the_missing(tmp_path):
    present = {gallery.ENTRIES[0].path, "synthetic/koopman_modes.png"}
    text = gallery.gallery_markdown(present)
    images = [line for line in text.splitlines() if line.startswith("![")]
    assert images == [
        f"![fig1_1: Fig 1.1](gallery/{gallery.image_name(gallery.ENTRIES[0])})",
        "![koopman_modes: Fig 5.10](gallery/synthetic_koopman_modes.png)",
    ]
    assert f"{len(gallery.ENTRIES) - 2} of the {len(gallery.ENTRIES)} figures" in text
    for e in gallery.ENTRIES:
        assert f"### `{e.path}` ({e.thesis})\n\n{e.sentence}" in text
    assert "not in this build" not in gallery.gallery_markdown({e.path for e in gallery.ENTRIES})


def test_the_hook_copies_the_figures_of_make_run_into_the_site(tmp_path):
    pytest.importorskip("mkdocs")
    from mkdocs.structure.files import Files

    hooks = _hooks()
    (tmp_path / "sweeps" / "synthetic").mkdir(parents=True)
    (tmp_path / "sweeps" / "fig3_2.png").write_bytes(b"png")
    (tmp_path / "sweeps" / "synthetic" / "koopman_spectrum.png").write_bytes(b"png")
    (tmp_path / "sweeps" / "synthetic" / "frames").mkdir()  # camera frames are not figures
    (tmp_path / "sweeps" / "synthetic" / "frames" / "rest_left.png").write_bytes(b"png")
    config = types.SimpleNamespace(
        config_file_path=str(tmp_path / "mkdocs.yml"),
        docs_dir=str(tmp_path / "docs"),
        site_dir=str(tmp_path / "site"),
        use_directory_urls=False,
        plugins=types.SimpleNamespace(_current_plugin="hooks"),
    )
    files = hooks.on_files(Files([]), config)
    assert sorted(f.src_uri for f in files) == [
        "gallery/fig3_2.png",
        "gallery/synthetic_koopman_spectrum.png",
    ]
    page = types.SimpleNamespace(file=types.SimpleNamespace(src_uri="gallery.md"))
    text = hooks.on_page_markdown("# G\n\n<!-- hosejax:gallery -->\n", page, config, files)
    assert text.count("![") == 2 and "](gallery/fig3_2.png)" in text
