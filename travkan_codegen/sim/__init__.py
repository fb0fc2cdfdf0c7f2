"""The LiDAR simulator: procedural street scenes (``scene``) ray-cast with real beam patterns (``lidar``)."""
