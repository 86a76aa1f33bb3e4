"""MkDocs hook: fills the generated parts of the reference pages.

A line that is exactly one of

    <!-- hosejax:config-reference -->
    <!-- hosejax:format-reference -->
    <!-- hosejax:cli-reference -->
    <!-- hosejax:model-reference NAME -->
    <!-- hosejax:gallery -->

is replaced by the Markdown that the matching function of `hosejax.reference` returns
(`config_reference()`, `format_reference()`, `cli_reference()`, `model_reference(NAME)`), so these
pages are generated from the code's own declarations (the model registry, the kernels' output
variables, the argparse parser) at every build, or, for the gallery, by
`hosejax.plots.gallery.gallery_markdown` with the figures the last `make run` left in `sweeps/`
(copied into the site's `gallery/` folder; a figure not drawn yet is listed without its image).
Any other `<!-- hosejax:... -->` line fails the build.
"""

from __future__ import annotations

import functools
import re
from pathlib import Path

from mkdocs.exceptions import PluginError

_PLACEHOLDER = re.compile(r"^<!--\s*hosejax:([a-z-]+)(?:\s+(\S+))?\s*-->\s*$", re.MULTILINE)


@functools.cache
def _reference():
    try:
        from hosejax import reference
    except Exception as err:  # an import error must name itself, not look like a Markdown problem
        raise PluginError(f"docs/hooks.py: cannot import hosejax.reference: {err!r}") from err
    return reference


@functools.cache
def _generate(kind: str, arg: str | None) -> str:
    ref = _reference()
    functions = {
        "config-reference": ref.config_reference,
        "format-reference": ref.format_reference,
        "cli-reference": ref.cli_reference,
    }
    if kind == "model-reference":
        if arg is None:
            raise PluginError("<!-- hosejax:model-reference NAME -->: the model NAME is missing")
        return ref.model_reference(arg)
    if kind not in functions:
        raise PluginError(
            f"unknown placeholder <!-- hosejax:{kind} -->; known: "
            + ", ".join([*functions, "model-reference NAME", "gallery"])
        )
    if arg is not None:
        raise PluginError(f"<!-- hosejax:{kind} --> takes no argument (got {arg!r})")
    return functions[kind]()


def _sweeps(config) -> Path:
    """The folder `make run` writes its figures into: sweeps/ beside mkdocs.yml."""
    return Path(config.config_file_path).resolve().parent / "sweeps"


def _gallery():
    try:
        from hosejax.plots import gallery
    except Exception as err:
        raise PluginError(f"docs/hooks.py: cannot import hosejax.plots.gallery: {err!r}") from err
    return gallery


_PRESENT: set[str] = set()


def on_files(files, config):
    """Add the figures of the last `make run` to the site, as gallery/NAME.png."""
    from mkdocs.structure.files import File

    gallery = _gallery()
    _PRESENT.clear()
    for e in gallery.ENTRIES:
        source = _sweeps(config) / e.path
        if source.is_file():
            files.append(
                File.generated(config, f"gallery/{gallery.image_name(e)}", abs_src_path=str(source))
            )
            _PRESENT.add(e.path)
    return files


def on_page_markdown(markdown: str, page, config, files) -> str:
    def replace(match: re.Match) -> str:
        try:
            if match.group(1) == "gallery":  # not cached: it depends on the figures present
                text = _gallery().gallery_markdown(set(_PRESENT))
            else:
                text = _generate(match.group(1), match.group(2))
        except PluginError as err:
            raise PluginError(f"{page.file.src_uri}: {err}") from err
        return text.rstrip("\n")

    return _PLACEHOLDER.sub(replace, markdown)
