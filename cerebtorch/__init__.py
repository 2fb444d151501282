"""cerebtorch: a cerebellar model that learns to throw.

Layers, each importing only those before it:
``physics`` (arm, ballistics, target, good window) <- ``network`` (spiking cells, encoding,
plasticity, Purkinje layer) <- ``task`` (one trial, curriculum) <- ``training`` (Lightning,
TensorBoard, CLI). ``analysis`` reads results and never feeds back.
"""

__version__ = "0.1.0"
