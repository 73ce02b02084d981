"""slipocp.slip."""
