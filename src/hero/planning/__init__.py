"""Collision world and collision-free, limit-respecting reference trajectories (joints + EE + base height)."""
