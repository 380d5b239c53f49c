"""Plugin sim_mujoco (being written)."""
