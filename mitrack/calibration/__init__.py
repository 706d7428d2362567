"""Cameras and their files (Calib.toml, OpenCV YAML, DLT coefficients), DLT estimation,
back-computation of camera parameters, restricted refinement and triangulation."""
