"""An LQR with a Kalman observer for pipealign (an example plugin)."""
