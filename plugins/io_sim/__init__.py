"""Plugin io_sim (being written)."""
