"""Benchmarks of softgrasp (``make bench``); results go to ``benchmarks/results/``."""
