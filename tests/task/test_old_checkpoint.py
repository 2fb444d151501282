"""Checkpoints and configs written by earlier versions still load, and a resumed run is byte for
byte the run that code wrote without a stop (fixtures/*/README.md):

- ``pre_plugin_run``: a checkpoint from before the plug-in layout;
- ``pre_backend_run``: a run from before the ``backend`` switch, whose config and checkpoint carry
  the two booleans ``fast`` and ``compiled_kernels`` (here ``true``, ``false``: ``grouped``).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import torch
import yaml

from conftest import run_cli

from cerebtorch.network.backend import Backend, choose_backend
from cerebtorch.runfiles.configs import read_config_file
from cerebtorch.runfiles.upgrades import upgrade_fingerprint
from cerebtorch.task.checkpoint_upgrades import backend_from_flags, upgrade_config_dict
from cerebtorch.task.config_io import config_from_dict
from cerebtorch.validation import ConfigError

FIXTURES = Path(__file__).parent / "fixtures"
PRE_PLUGIN, PRE_BACKEND = FIXTURES / "pre_plugin_run", FIXTURES / "pre_backend_run"
ROOT = Path(__file__).resolve().parents[2]

# what the two booleans chose (the rule the code applied before the switch): fast false ->
# reference anywhere; fast with compiled kernels -> compiled on the CPU, grouped on a GPU; fast
# without -> grouped anywhere
EARLIER_CHOICE = {(False, True): ("reference", "reference"), (False, False): ("reference", "reference"),
                  (True, True): ("compiled", "grouped"), (True, False): ("grouped", "grouped")}


def _resume(tmp_path, fixture: Path, config: Path, *extra: str, returncode: int = 0):
    run = tmp_path / "r" / "version_0"
    (run / "checkpoints").mkdir(parents=True, exist_ok=True)
    shutil.copy(fixture / "last.ckpt", run / "checkpoints" / "last.ckpt")
    shutil.copy(fixture / "trials_12.csv", run / "trials.csv")
    proc = run_cli("fit", "--config", str(config), "--run.root", str(tmp_path), "--run.name", "r",
                   "--model.n_trials", "16", "--ckpt_path", str(run / "checkpoints" / "last.ckpt"), *extra, cwd=tmp_path)
    assert proc.returncode == returncode, proc.stderr[-3000:]
    return run / "trials.csv", proc


def test_a_pre_plugin_checkpoint_resumes_to_the_uninterrupted_run(tmp_path):
    """It carries no config fingerprint (older than the digest): refused, as any checkpoint that
    cannot be shown to be of this config, until ``--run.allow_config_change true`` says to go on."""
    trials, proc = _resume(tmp_path, PRE_PLUGIN, ROOT / "configs" / "tiny.yaml", returncode=2)
    assert "holds no config fingerprint" in proc.stderr and "--run.allow_config_change true" in proc.stderr
    assert trials.read_bytes() == (PRE_PLUGIN / "trials_12.csv").read_bytes()
    trials, proc = _resume(tmp_path, PRE_PLUGIN, ROOT / "configs" / "tiny.yaml", "--run.allow_config_change", "true")
    assert trials.read_bytes() == (PRE_PLUGIN / "trials_16.csv").read_bytes()


def test_a_run_from_before_the_backend_switch_resumes_from_its_own_config_to_the_uninterrupted_run(tmp_path):
    """The old config.yaml (fast/compiled_kernels, the neuron's old class path) is the --config,
    and the checkpoint's fingerprint carries the booleans: both are read in today's keys."""
    trials, _ = _resume(tmp_path, PRE_BACKEND, PRE_BACKEND / "config.yaml")
    assert trials.read_bytes() == (PRE_BACKEND / "trials_16.csv").read_bytes()


def test_a_config_from_before_the_backend_switch_reads_as_the_backend_it_chose():
    assert read_config_file(PRE_BACKEND / "config.yaml").backend == "grouped"
    raw = yaml.safe_load((PRE_BACKEND / "config.yaml").read_text())["model"]["config"]
    assert (raw["fast"], raw["compiled_kernels"]) == (True, False)
    assert config_from_dict(raw).backend == "grouped"


def test_the_checkpoints_fingerprint_reads_as_the_backend_it_chose():
    meta = torch.load(PRE_BACKEND / "last.ckpt", weights_only=True)["cerebtorch"]["model"]
    assert (meta["config.fast"], meta["config.compiled_kernels"]) == ("true", "false")
    upgraded = upgrade_fingerprint(meta)
    assert upgraded["config.backend"] == '"grouped"'
    assert "config.fast" not in upgraded and "config.compiled_kernels" not in upgraded
    assert {k: v for k, v in upgraded.items() if k != "config.backend"} == {
        k: v for k, v in meta.items() if k not in ("config.fast", "config.compiled_kernels")}


@pytest.mark.parametrize("flags", list(EARLIER_CHOICE))
def test_each_pair_of_booleans_maps_to_the_backend_the_earlier_rule_ran(flags):
    backend = backend_from_flags(*flags)
    cpu, gpu = EARLIER_CHOICE[flags]
    assert choose_backend("cpu", backend) is Backend(cpu)
    assert choose_backend("cuda", backend) is Backend(gpu)
    assert upgrade_config_dict(dict(zip(("fast", "compiled_kernels"), flags), dt_s=0.001)) == {
        "dt_s": 0.001, "backend": backend}


def test_one_old_boolean_alone_keeps_the_others_default():
    assert upgrade_config_dict({"fast": False}) == {"backend": "reference"}
    assert upgrade_config_dict({"compiled_kernels": False}) == {"backend": "grouped"}
    config = {"dt_s": 0.001}
    assert upgrade_config_dict(config) is config


def test_old_booleans_beside_the_backend_or_not_booleans_are_refused_by_name():
    with pytest.raises(ConfigError, match="backend replaces fast and compiled_kernels.*also given: fast"):
        config_from_dict({"fast": True, "backend": "reference"})
    with pytest.raises(ConfigError, match="compiled_kernels must be true or false"):
        upgrade_config_dict({"compiled_kernels": "no"})


def test_a_moved_neuron_class_path_reads_as_its_new_one_wherever_it_stands():
    old = "cerebtorch.network.neurons.AdaptiveThresholdParams"
    config = {"encoding": {"granule_neuron": {"class_path": old, "init_args": {"tau_membrane_s": 0.003}}},
              "learner": {"class_path": "cerebtorch.learners.cerebellar.CerebellarParams",
                          "init_args": {"purkinje": {"neuron": {"class_path": old}}}}}
    read = config_from_dict(config)
    assert read.encoding.granule_neuron.tau_membrane_s == 0.003
    assert type(read.learner.purkinje.neuron).__module__ == "cerebtorch.network.adaptive_threshold"
    assert upgrade_config_dict({"dt_s": 0.001, "encoding": {}}) == {"dt_s": 0.001, "encoding": {}}
    assert upgrade_fingerprint({"config.encoding.granule_neuron.class_path": f'"{old}"'}) == {
        "config.encoding.granule_neuron.class_path": '"cerebtorch.network.adaptive_threshold.AdaptiveThresholdParams"'}
