"""Application layer: run the graph, record and replay MCAP, report."""
