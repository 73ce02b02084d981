"""slipocp.model.planar."""
