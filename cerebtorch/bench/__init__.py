"""Benchmarks: ``cerebtorch bench`` (:mod:`cerebtorch.bench.bench`), the reference network
(:mod:`cerebtorch.bench.reference`) and its Brian2 / BindsNET versions (:mod:`cerebtorch.bench.peers`)."""
