"""What is not yet an option: fitting the ellipsoids' sizes to a run's images. Nothing outside
this package imports it."""
