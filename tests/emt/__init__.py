"""Validation of the EMT engine (rlspaace.emt) against the independent references in tests/reference."""
