"""Self-tests of the independent references in tests/reference."""
