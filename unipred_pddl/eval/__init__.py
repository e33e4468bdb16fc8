"""Experiments and evaluation: learned-model evaluation (``learned``), benchmarks (``bench_*``)."""
