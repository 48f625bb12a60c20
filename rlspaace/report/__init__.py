"""Reports: metric tables (tables) and figures (plots) of result files."""
