"""The models: KAN and TravKAN, training, checkpoints, the type registry, the baselines and the metrics of a score."""
