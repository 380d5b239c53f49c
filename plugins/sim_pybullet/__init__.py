"""Plugin sim_pybullet (being written)."""
