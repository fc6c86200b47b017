"""Pose estimation: odometry for scans without poses and relocalisation into a stored map."""
