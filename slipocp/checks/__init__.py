"""slipocp.checks."""
