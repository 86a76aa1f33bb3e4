"""The tutorials run as written: every ```sh block of docs/tutorials/*.md, in page order.

Each block runs as one bash script (`set -e -o pipefail`, traced with `-x`) from the repository root
with `.venv/bin` first on PATH, so `hosejax` resolves as it does after `source .venv/bin/activate`.
The tutorials read what the main job wrote, so these tests need `make run` first and are skipped unless
HOSEJAX_TUTORIALS=1 (`make tutorials` does both). ```bash blocks (cluster scripts) and ```text or
```console blocks (example output) are not run.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TUTORIALS = ROOT / "docs" / "tutorials"
#: the last thing `make run` writes: if it is there, the main job has run to its end
MAIN_JOB_DONE = ROOT / "sweeps" / "flapping" / "koopman.h5"
#: a fenced block that starts with ```sh on its own line, up to the closing fence
SH_BLOCK = re.compile(r"^```sh[ \t]*\n(.*?)^```[ \t]*$", re.MULTILINE | re.DOTALL)

pytestmark = pytest.mark.skipif(
    os.environ.get("HOSEJAX_TUTORIALS") != "1",
    reason="the tutorials need `make run` first: run them with `make tutorials` (HOSEJAX_TUTORIALS=1)",
)


def nav_order() -> list[Path]:
    """The tutorial pages in the order of the site's navigation (mkdocs.yml), then any others."""
    text = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    listed = [ROOT / "docs" / m for m in re.findall(r"(tutorials/[\w.-]+\.md)", text)]
    pages = sorted(TUTORIALS.glob("*.md"))
    ordered = [p for p in dict.fromkeys(listed) if p in pages]
    return ordered + [p for p in pages if p not in ordered]


def sh_blocks(page: Path) -> list[str]:
    return [m.group(1) for m in SH_BLOCK.finditer(page.read_text(encoding="utf-8"))]


def environment() -> dict[str, str]:
    env = dict(os.environ)
    venv_bin = ROOT / ".venv" / "bin"
    bin_dir = venv_bin if venv_bin.is_dir() else Path(sys.executable).parent
    env["PATH"] = f"{bin_dir}{os.pathsep}{env.get('PATH', '')}"
    env["MPLBACKEND"] = "Agg"
    return env


@pytest.mark.parametrize("page", nav_order(), ids=lambda p: p.stem)
def test_tutorial_runs_as_written(page: Path):
    assert MAIN_JOB_DONE.exists(), (
        f"{MAIN_JOB_DONE.relative_to(ROOT)} is missing: run `make run` first"
    )
    blocks = sh_blocks(page)
    assert blocks, f"{page.relative_to(ROOT)} has no ```sh block"
    env = environment()
    for i, block in enumerate(blocks, 1):
        start = time.perf_counter()
        proc = subprocess.run(
            ["bash", "-e", "-o", "pipefail", "-x", "-c", block],
            cwd=ROOT,
            env=env,
            capture_output=True,
            text=True,
            timeout=900,
        )
        if proc.returncode != 0:
            pytest.fail(
                f"{page.relative_to(ROOT)}, ```sh block {i} of {len(blocks)} exited with "
                f"{proc.returncode} after {time.perf_counter() - start:.1f} s:\n{block}\n"
                f"--- stderr (the failing command is the last '+' line) ---\n{proc.stderr[-6000:]}",
                pytrace=False,
            )
