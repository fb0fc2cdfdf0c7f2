"""The default trained model (train/default), packaged so an installed wheel can export."""
