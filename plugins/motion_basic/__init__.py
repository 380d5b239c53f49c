"""Plugin motion_basic (being written)."""
