"""`hosejax examples`: copy the example configs (one per thesis figure, the flutter maps, the fits) and
their data into a folder, for a hosejax installed with pip (the repository's configs/ is not there)."""

from __future__ import annotations

import shlex
import shutil
from pathlib import Path

__all__ = ["add_parser", "run", "PATTERNS", "source", "example_files"]

#: the one line `hosejax --help` shows for this command
HELP = "copy the example configs and their data into a folder"

#: the files of the examples folder that are examples (setup.py ships the same as package data)
PATTERNS = ("*.yaml", "README.md", "data/*")


def add_parser(sub) -> None:
    examples = sub.add_parser(
        "examples",
        help=HELP,
        description="Copy the example configs (the configs/ folder of the hosejax repository: one "
        "per figure of the thesis, the 4-D sweep, the m-point and flutter studies and the fits) and "
        "the data they read into DIR, created if missing. If any of the files exists in DIR already, "
        "nothing is copied (--force replaces them). Then run one from any folder: `hosejax sweep "
        "DIR/fig3_2.yaml` (or `hosejax fit DIR/fit_equilibria.yaml`). A config reads its data "
        "relative to itself and writes its result under sweeps/ in the folder the command runs in "
        "(sweeps/fig3_2.h5; --out puts it elsewhere); `hosejax plot sweeps/fig3_2.h5` draws it.",
    )
    examples.add_argument("dir", metavar="DIR", help="the folder to copy them into")
    examples.add_argument(
        "--force", action="store_true", help="replace the files that exist in DIR already"
    )
    examples.set_defaults(run=run)


def source() -> Path:
    """The folder of the example configs: hosejax/examples in an installed hosejax; configs/ of the
    repository when hosejax runs from its checkout (an editable install)."""
    import hosejax

    package = Path(hosejax.__file__).resolve().parent
    checkout = package.parent / "configs"
    for folder in (package / "examples", checkout):
        if (folder / "fig3_2.yaml").is_file() and (folder is not checkout or _is_checkout(package)):
            return folder
    raise FileNotFoundError(
        f"the example configs are missing from this hosejax ({package / 'examples'}); reinstall it"
    )


def _is_checkout(package: Path) -> bool:
    import tomllib

    try:
        with open(package.parent / "pyproject.toml", "rb") as f:
            return tomllib.load(f).get("project", {}).get("name") == "hosejax"
    except (OSError, ValueError):
        return False


def example_files(folder: Path) -> list[Path]:
    """The example files in `folder`, relative to it, sorted."""
    found = {p.relative_to(folder) for pattern in PATTERNS for p in folder.glob(pattern)}
    return sorted(p for p in found if (folder / p).is_file())


def run(args) -> int:
    from hosejax.h5files import OutputError

    folder = source()
    files = example_files(folder)
    target = Path(args.dir)
    if target.exists() and not target.is_dir():
        raise OutputError(f"{target} is a file; give a folder to copy the examples into")
    folders = {p for f in files for p in f.parents if p != Path(".")}
    blocked = sorted(p for p in folders if (target / p).exists() and not (target / p).is_dir())
    if blocked:
        raise OutputError(f"{target / blocked[0]} is a file where the examples need a folder")
    there = [f for f in files if (target / f).exists() or (target / f).is_symlink()]
    if there and not args.force:
        them = "them" if len(there) > 1 else "it"
        raise OutputError(
            f"{target} has {', '.join(map(str, there))} already; nothing copied "
            f"(--force replaces {them})"
        )
    for name in files:
        (target / name).parent.mkdir(parents=True, exist_ok=True)
        if (target / name).is_symlink():
            (target / name).unlink()  # --force replaces the link, not the file it points to
        shutil.copyfile(folder / name, target / name)
        print(target / name)
    shown = shlex.quote(str(target / "fig3_2.yaml"))
    print(
        f"copied {len(files)} files to {target}; next: hosejax sweep {shown} "
        "(writes sweeps/fig3_2.h5 in the current folder), then hosejax plot sweeps/fig3_2.h5"
    )
    return 0
