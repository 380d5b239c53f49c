"""Plugin agent_dq (being written)."""
