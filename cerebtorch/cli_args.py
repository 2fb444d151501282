"""Command-line parsing for the project's small commands and studies: one line per error.

argparse prints its whole usage block before the one useful line and exits; these parsers raise
:class:`~cerebtorch.validation.ConfigError` with that line instead (the console command's guard
prints it and exits 2), and take no abbreviations of an option.
"""

from __future__ import annotations

import argparse

from cerebtorch.validation import ConfigError


class OneLineParser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` whose errors are one :class:`ConfigError` naming ``--help``."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        raise ConfigError(f"{message} ({self.prog} --help lists the options)")
