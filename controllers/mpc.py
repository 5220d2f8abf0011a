"""MPC (next commit)."""
