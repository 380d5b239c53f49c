"""Plugin sim_jsbsim (being written)."""
