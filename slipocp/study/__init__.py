"""slipocp.study.run."""
