"""This package's installed version: part of every run's store key and of every exported file.
Light on purpose (no pandas): the CLI's `--version` imports it."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version


def package_version() -> str:
    """The installed version of v2v-sim ("unknown" when running from a source tree)."""
    try:
        return version("v2v-sim")
    except PackageNotFoundError:  # pragma: no cover - running from a source tree
        return "unknown"
