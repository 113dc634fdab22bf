"""Package discovery for the wheel: every fttestbed subpackage (find_packages), plus the
bundled data folders, which live at the repository's top level and are installed as
fttestbed/models and fttestbed/scenarios (pyproject.toml maps them with package-dir and
lists their files with package-data). Everything else is in pyproject.toml."""

from setuptools import find_packages, setup

setup(packages=[*find_packages(include=["fttestbed", "fttestbed.*"]), "fttestbed.models", "fttestbed.scenarios"])
