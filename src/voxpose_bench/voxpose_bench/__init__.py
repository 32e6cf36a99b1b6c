"""Benchmarks, evaluation against ground truth and figures: above the stages (README: Benchmarks)."""
