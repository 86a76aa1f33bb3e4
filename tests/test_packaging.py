"""The package as pip installs it: the wheel (built offline, without build isolation) carries the example
configs and their data, the LICENSE and py.typed; installed into a fresh virtual environment outside the
repository, `hosejax examples`, `hosejax sweep` and `hosejax plot` work from any folder; and a result
records a git commit only when hosejax runs from a hosejax checkout, never the commit of the user's own
repository it happens to be installed in."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import h5py
import pytest

from hosejax.cli.examples import example_files
from hosejax.h5files import checkout_commit, git_commit

ROOT = Path(__file__).resolve().parents[1]
#: what the wheel is built from (everything else in the repository stays out of it)
SOURCES = ("hosejax", "configs", "pyproject.toml", "setup.py", "README.md", "LICENSE")

GIT = shutil.which("git")
needs_git = pytest.mark.skipif(GIT is None, reason="needs the git command")


def _setuptools_ok() -> bool:
    try:
        import setuptools
    except ImportError:
        return False
    return tuple(int(p) for p in setuptools.__version__.split(".")[:2]) >= (77, 0)


def _env(**extra) -> dict[str, str]:
    env = {
        k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "GIT_", "VIRTUAL_ENV"))
    }
    return {**env, "HOSEJAX_CPU_DEVICES": "1", "HOSEJAX_CACHE_DIR": "off", **extra}


def _git(*args, cwd: Path) -> str:
    out = subprocess.run(
        [GIT, "-c", "user.name=hosejax test", "-c", "user.email=test@example.org", *args],
        cwd=cwd,
        env=_env(),
        capture_output=True,
        text=True,
        check=True,
    )
    return out.stdout.strip()


def _repo(path: Path, files: dict[str, str]) -> str:
    """A git repository at `path` with `files` committed; its commit."""
    path.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (path / name).parent.mkdir(parents=True, exist_ok=True)
        (path / name).write_text(text)
    _git("init", "-q", cwd=path)
    _git("add", "-A", cwd=path)
    _git("commit", "-q", "-m", "start", cwd=path)
    return _git("rev-parse", "HEAD", cwd=path)


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    if not _setuptools_ok():
        pytest.skip("building the wheel offline needs setuptools>=77 (the test extra)")
    src = tmp_path_factory.mktemp("src")
    for name in SOURCES:
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, src / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(ROOT / name, src / name)
    out = tmp_path_factory.mktemp("wheel")
    build = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--no-index"]
        + ["--disable-pip-version-check", "-q", "-w", str(out), str(src)],
        cwd=out,
        env=_env(),
        capture_output=True,
        text=True,
    )
    assert build.returncode == 0, build.stdout + build.stderr
    (path,) = out.glob("hosejax-*.whl")
    return path


def test_the_wheel_carries_the_examples_license_and_py_typed(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    examples = {
        n.removeprefix("hosejax/examples/") for n in names if n.startswith("hosejax/examples/")
    }
    assert examples == {str(p) for p in example_files(ROOT / "configs")}
    assert {"data/equilibria_xi2.csv", "fig3_2.yaml", "README.md"} <= examples
    assert "hosejax/py.typed" in names and "hosejax/cli/examples.py" in names
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names)
    assert not any(n.startswith(("tests/", "configs/", "docs/", "sweeps/")) for n in names)
    for name in examples:  # the same bytes as the repository's configs/
        assert (
            zipfile.ZipFile(wheel).read(f"hosejax/examples/{name}")
            == (ROOT / "configs" / name).read_bytes()
        )


@needs_git
def test_installed_in_a_users_repository_examples_sweep_and_plot_work(wheel, tmp_path):
    # the user's own project, a git repository, with a virtual environment inside it
    project = tmp_path / "project"
    _repo(project, {"README.md": "the user's project\n", "pyproject.toml": 'name = "mine"\n'})
    venv = project / ".venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    install = subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps", "--no-index"]
        + ["--disable-pip-version-check", "-q", str(wheel)],
        env=_env(),
        capture_output=True,
        text=True,
    )
    assert install.returncode == 0, install.stdout + install.stderr
    # hosejax's dependencies from this environment, after the new one's site-packages (a plain path:
    # this environment's editable hosejax finder, a .pth of its own site dir, is not run)
    purelib = subprocess.run(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    (Path(purelib) / "hosejax-test-deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")

    work = project / "work"
    work.mkdir()

    def run(*args, exe="hosejax"):
        done = subprocess.run(
            [str(venv / "bin" / exe), *args], cwd=work, env=_env(), capture_output=True, text=True
        )
        return done.returncode, done.stdout, done.stderr

    code, out, err = run("-c", "import hosejax; print(hosejax.__file__)", exe="python")
    assert code == 0, err
    assert Path(out.strip()).resolve() == (Path(purelib) / "hosejax" / "__init__.py").resolve()

    code, out, err = run("examples", "ex")
    assert code == 0, err
    assert "hosejax sweep ex/fig3_2.yaml" in out
    copied = example_files(work / "ex")
    assert copied == example_files(ROOT / "configs")
    assert all(
        (work / "ex" / p).read_bytes() == (ROOT / "configs" / p).read_bytes() for p in copied
    )
    (work / "ex" / "fig3_2.yaml").write_text("# mine\n")
    code, out, err = run("examples", "ex")  # refused, nothing replaced
    assert code == 2 and out == "" and "fig3_2.yaml" in err and "--force" in err
    assert (work / "ex" / "fig3_2.yaml").read_text() == "# mine\n"
    assert run("examples", "ex", "--force")[0] == 0
    assert (work / "ex" / "fig3_2.yaml").read_bytes() == (ROOT / "configs/fig3_2.yaml").read_bytes()

    # a fit config finds its data beside itself, from another folder
    code, out, err = run(
        "-c",
        "from hosejax.inverse.config import load_fit; "
        "print(load_fit('ex/fit_equilibria.yaml').data.positions.size)",
        exe="python",
    )
    assert code == 0 and int(out) > 0, err

    # the smallest sweep, from the examples folder's config; its result lands in ./sweeps
    code, out, err = run("sweep", "ex/fig3_2.yaml", "grid.u0.num=201", "--quiet")
    assert code == 0, err
    result = work / "sweeps" / "fig3_2.h5"
    assert result.is_file()
    code, out, err = run("plot", str(result))
    assert code == 0, err
    assert (work / "sweeps" / "fig3_2.png").is_file()
    with h5py.File(result, "r") as f:
        assert f.attrs["hosejax_version"] == "0.1.0"
        assert "git_commit" not in f.attrs  # not the commit of the user's project


def test_examples_copies_nothing_when_one_file_is_there(tmp_path, capsys):
    from hosejax.cli import main

    target = tmp_path / "ex"
    (target / "data").mkdir(parents=True)
    (target / "data" / "equilibria_xi2.csv").write_text("mine\n")
    assert main(["examples", str(target)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and "data/equilibria_xi2.csv" in err
    assert sorted(p.name for p in target.rglob("*")) == ["data", "equilibria_xi2.csv"]
    (tmp_path / "file").write_text("")
    assert main(["examples", str(tmp_path / "file")]) == 2
    assert "is a file" in capsys.readouterr().err
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "data").write_text("")  # a file where the data folder goes
    assert main(["examples", str(tmp_path / "other"), "--force"]) == 2
    assert "is a file where" in capsys.readouterr().err
    assert [p.name for p in (tmp_path / "other").iterdir()] == ["data"]
    assert main(["examples", str(target / "new" / "deeper")]) == 0  # created, parents too
    out = capsys.readouterr().out
    assert f"hosejax sweep {target / 'new' / 'deeper' / 'fig3_2.yaml'}" in out
    assert (target / "new" / "deeper" / "data" / "equilibria_xi2.csv").is_file()


# ---- git_commit ---------------------------------------------------------------------------------

HOSEJAX_PYPROJECT = '[project]\nname = "hosejax"\nversion = "0.1.0"\n'


@needs_git
def test_git_commit_is_this_checkouts_when_hosejax_runs_from_it():
    if not (ROOT / ".git").exists():
        pytest.skip("hosejax does not run from a git checkout here")
    head = _git("rev-parse", "HEAD", cwd=ROOT)
    assert git_commit() in (head, f"{head}-dirty")


@needs_git
def test_git_commit_of_a_hosejax_checkout(tmp_path):
    files = {"pyproject.toml": HOSEJAX_PYPROJECT, "hosejax/__init__.py": ""}
    head = _repo(tmp_path / "hosejax-src", files)
    package = tmp_path / "hosejax-src" / "hosejax"
    assert checkout_commit(package) == head
    (package / "__init__.py").write_text("# changed\n")
    assert checkout_commit(package) == f"{head}-dirty"


@needs_git
@pytest.mark.parametrize(
    "where",
    [
        ".venv/lib/python3.11/site-packages/hosejax",  # a virtual environment in the user's repository
        "vendor/hosejax",  # a copy somewhere in their tree
        "hosejax",  # at the top of a repository that is not hosejax's
    ],
)
def test_no_git_commit_inside_someone_elses_repository(tmp_path, where):
    files = {"pyproject.toml": '[project]\nname = "mine"\n', f"{where}/__init__.py": ""}
    _repo(tmp_path / "project", files)
    assert checkout_commit(tmp_path / "project" / where) is None


def test_no_git_commit_outside_a_repository(tmp_path):
    (tmp_path / "pyproject.toml").write_text(HOSEJAX_PYPROJECT)  # no .git beside it
    (tmp_path / "hosejax").mkdir()
    assert checkout_commit(tmp_path / "hosejax") is None


@needs_git
def test_no_git_commit_for_a_hosejax_source_tree_inside_another_repository(tmp_path):
    # hosejax's sources (its pyproject, no .git of their own) vendored into a user's repository
    files = {"pyproject.toml": HOSEJAX_PYPROJECT, "hosejax/__init__.py": ""}
    _repo(tmp_path / "project", {f"third_party/hosejax-src/{k}": v for k, v in files.items()})
    assert checkout_commit(tmp_path / "project/third_party/hosejax-src/hosejax") is None
