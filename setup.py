"""Packaging beyond pyproject.toml: the shipped designs.

The designs live in the repository's ``designs/`` and install as the package
``safegrasp.designs`` (data only: ``*.toml`` and ``README.md``, see
``[tool.setuptools.package-data]``); every other package is found under
``safegrasp/``.  Everything else is in ``pyproject.toml``.
"""
from setuptools import find_packages, setup

setup(packages=find_packages(include=["safegrasp", "safegrasp.*"]) + ["safegrasp.designs"],
      package_dir={"safegrasp.designs": "designs"})
