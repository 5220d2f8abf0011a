"""The vision library: what must work on real photographs. The OCamCalib camera model and its
kernels, the rig's geometry as the sensor assumes it, laser extraction, reconstruction and the
circle fits, image files, the calibration target's description and single-snapshot
calibration. Imports nothing of the world, the env or the protocol."""
