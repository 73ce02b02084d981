"""slipocp.tracking.track."""
