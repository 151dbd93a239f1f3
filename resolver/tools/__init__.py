"""Tools on top of the library: benchmarks, baselines, comparison, output writers, plots, CLI."""
