"""Evaluation: metric tables, per-frame timing and sizes, ablations, RESULTS.md (the metrics: ``model.metrics``)."""
