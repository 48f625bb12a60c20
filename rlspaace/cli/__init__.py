"""Command line (typer): parse, call, print (commands); the progress display (progress)."""
