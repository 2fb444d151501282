"""The run's config.yaml is written with its None entries, through the keyword the installed
jsonargparse takes for that (``skip_none`` is deprecated from 4.49 and gone in 5.0)."""

from __future__ import annotations

import warnings
from pathlib import Path

import yaml
from jsonargparse import ArgumentParser

from cerebtorch.training.placement import keep_none_kwargs


def test_save_keeps_none_entries_without_a_deprecation_warning(tmp_path: Path):
    parser = ArgumentParser()
    parser.add_argument("--ckpt_path", type=int | None, default=None)
    parser.add_argument("--n_trials", type=int, default=3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")                 # a deprecated keyword would fail here
        parser.save(parser.parse_args([]), str(tmp_path / "config.yaml"), **keep_none_kwargs())
    assert yaml.safe_load((tmp_path / "config.yaml").read_text()) == {"ckpt_path": None, "n_trials": 3}


def test_a_run_config_keeps_its_none_entries(tiny_run: Path):
    """The real run's config.yaml says null where a setting is None (here the resume path)."""
    config = yaml.safe_load((tiny_run / "config.yaml").read_text())
    assert "ckpt_path" in config and config["ckpt_path"] is None
