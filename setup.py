"""The repository's `estimators/` and `experiments/` install as `rigidbench.estimators` and `rigidbench.experiments`
(docs/design.md, Sec. 1): pyproject.toml's package finder cannot prefix names, so the packages are listed here."""

from setuptools import find_packages, setup

SUBPACKAGES = ("estimators", "experiments")

setup(
    package_dir={"rigidbench": "rigidbench", **{f"rigidbench.{name}": name for name in SUBPACKAGES}},
    packages=["rigidbench", *(f"rigidbench.{p}" for p in find_packages(include=[f"{n}*" for n in SUBPACKAGES]))],
)
