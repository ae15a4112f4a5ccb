"""pybullet scenes, robots, RGB-D camera and TUM-format recording/reading (no simulated time)."""
