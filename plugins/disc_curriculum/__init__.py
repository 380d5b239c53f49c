"""Plugin disc_curriculum (being written)."""
