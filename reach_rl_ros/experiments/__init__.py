"""The paper's experiments: protocol and summaries, figure conditions, the shortest path and
oracle, and the figures."""
