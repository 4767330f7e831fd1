"""The harness's version, in one place: the package metadata, ``harness --version`` and every
results row's ``harness_version`` read it from here."""

__version__ = "0.2.0"
