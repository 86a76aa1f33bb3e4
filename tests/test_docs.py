"""The documentation: the MkDocs site builds offline with no warning, and the README stays short.

`mkdocs build --strict` turns every warning (a broken link, a page missing from the nav, an API page
whose `::: module` does not import, a docstring the handler cannot parse) into a failure; the build runs
with the network pointed at a closed port, so a plugin that tried to fetch something would fail too.
The generated reference pages (hosejax/reference.py through docs/hooks.py) are built as part of it.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
README = ROOT / "README.md"
#: places the docs must not point to: folders and notes outside the project
FORBIDDEN = re.compile(r"\.\./shared|\bNOTES\.md\b|\bDESIGN\.md\b|\bSTYLE\.md\b")
PLACEHOLDER = re.compile(r"<!--\s*hosejax:")


def pages() -> list[Path]:
    return sorted(DOCS.rglob("*.md"))


def test_site_builds_offline_without_warnings(tmp_path):
    env = dict(os.environ)
    closed = "http://127.0.0.1:9"  # nothing listens there: any HTTP(S) fetch fails at once
    env.update(
        HTTP_PROXY=closed,
        HTTPS_PROXY=closed,
        http_proxy=closed,
        https_proxy=closed,
        NO_PROXY="",
        no_proxy="",
        NO_MKDOCS_2_WARNING="1",
        MPLBACKEND="Agg",
    )
    site = tmp_path / "site"
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    output = proc.stdout + proc.stderr
    assert proc.returncode == 0, f"mkdocs build --strict failed:\n{output[-8000:]}"
    warnings = [line for line in output.splitlines() if re.search(r"\bWARNING\b|\bERROR\b", line)]
    assert not warnings, "mkdocs build printed warnings:\n" + "\n".join(warnings)
    for page in (
        "index.html",
        "reference/config.html",
        "reference/file-format.html",
        "reference/cli.html",
    ):
        assert (site / page).exists(), f"{page} was not built"
    for html in site.rglob("*.html"):
        text = html.read_text(encoding="utf-8")
        assert not PLACEHOLDER.search(text), (
            f"{html.relative_to(site)}: a placeholder was not filled"
        )
    cli = (site / "reference" / "cli.html").read_text(encoding="utf-8")
    for command in ("sweep", "plot", "fit", "flutter", "track", "koopman", "synth"):
        assert f"hosejax {command}" in cli, f"the CLI reference lacks `hosejax {command}`"


def test_readme_is_short_and_starts_with_the_two_commands():
    text = README.read_text(encoding="utf-8")
    size = len(text.encode("utf-8"))
    assert size <= 8 * 1024, (
        f"README.md is {size} bytes; keep it at most 8 KB (the rest is in docs/)"
    )
    first_block = re.search(r"^```sh\n(.*?)^```", text, re.MULTILINE | re.DOTALL)
    assert first_block, "README.md has no ```sh block"
    commands = [line.split("#")[0].strip() for line in first_block.group(1).splitlines()]
    assert commands[:2] == ["make run", "make test"], f"the first commands are {commands[:2]}"
    assert ".venv/bin/hosejax" in text and "source .venv/bin/activate" in text
    for link in re.findall(r"\]\(((?:docs/)[^)#\s]+)", text):
        assert (ROOT / link).exists(), f"README.md links to {link}, which does not exist"


@pytest.mark.parametrize("path", [README, *pages()], ids=lambda p: str(p.relative_to(ROOT)))
def test_no_page_points_outside_the_project(path):
    text = path.read_text(encoding="utf-8")
    match = FORBIDDEN.search(text)
    assert not match, f"{path.relative_to(ROOT)} mentions {match.group(0)!r}"


def test_every_tutorial_has_commands_to_run():
    for page in sorted((DOCS / "tutorials").glob("*.md")):
        text = page.read_text(encoding="utf-8")
        assert re.search(r"^```sh[ \t]*$", text, re.MULTILINE), f"{page.name} has no ```sh block"
