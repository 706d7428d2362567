"""The body: pose-variable table, body files (segments, ellipsoids, lofts), forward
kinematics (numpy and Dr.Jit) and triangle meshes. Knows nothing of rendering."""
