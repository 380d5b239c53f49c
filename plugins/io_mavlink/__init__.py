"""Plugin io_mavlink (being written)."""
