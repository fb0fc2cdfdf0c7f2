"""The models: the KAN layer and TravKAN, training, checkpoints, the model-type registry and the baselines."""
