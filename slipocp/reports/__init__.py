"""slipocp.reports."""
