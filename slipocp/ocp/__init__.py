"""slipocp.ocp."""
