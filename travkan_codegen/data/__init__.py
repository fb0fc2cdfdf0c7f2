"""The data stage: scans and their readers, the polar grid, per-cell features and labels, feature tables."""
