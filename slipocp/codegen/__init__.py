"""slipocp.codegen."""
