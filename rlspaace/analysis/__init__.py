"""Analysis of a plant or a trace, no simulation: metrics of a trace (metrics), the start's
operating point and its feasibility (operating_point)."""
