"""Benchmarks and the ground-truth metrics they (and the quality tests) share."""
