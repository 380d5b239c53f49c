"""Plugin ctrl_pi (being written)."""
