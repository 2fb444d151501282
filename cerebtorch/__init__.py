"""cerebtorch: a cerebellar model that learns to throw.

Layers, each importing only those before it (tests/test_layers.py; docs/extending.md):
``physics``, ``network`` <- ``learners`` <- ``task`` <- ``runfiles`` <- ``training``, ``analysis``,
``studies``, ``bench`` <- ``commands``. Analysis reads runs and never feeds the trainer.
"""

__version__ = "0.1.0"
