"""Evaluation: metrics, metric tables, per-frame timing and sizes, ablations, and RESULTS.md."""
