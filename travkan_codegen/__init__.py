"""travkan-codegen: LiDAR traversability KAN (TravKAN) to dependency-free C and NumPy."""

__version__ = "0.1.0"
