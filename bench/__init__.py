"""Benchmarks: kernel speed, synthesis time, sweep throughput (``make bench``)."""
