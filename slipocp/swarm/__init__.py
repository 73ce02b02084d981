"""slipocp.swarm.pso."""
