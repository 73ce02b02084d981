"""slipocp.recovery."""
