"""The part of the build that pyproject.toml cannot say: the example configs live in configs/ at the top
of the repository (where `make run`, the docs and the tests use them) and ship inside the package as
hosejax/examples/ (what `hosejax examples DIR` copies out). Everything else is in pyproject.toml."""

from setuptools import find_packages, setup

setup(
    packages=[
        *find_packages(include=["hosejax", "hosejax.*"]),
        "hosejax.examples",
        "hosejax.examples.data",
    ],
    package_dir={"hosejax.examples": "configs"},  # hosejax.examples.data is configs/data
    # the same files as hosejax.cli.examples.PATTERNS (tests/test_packaging.py checks the wheel)
    package_data={
        "hosejax": ["py.typed"],
        "hosejax.examples": ["*.yaml", "README.md"],
        "hosejax.examples.data": ["*"],
    },
)
