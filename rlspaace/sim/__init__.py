"""Simulation layer: scenario -> plant and controller rows (build), the one run and metrics
path of evaluation runs and training episodes (runner), whether a training file fits its
scenario (table_fit), and the library functions on top of them (library)."""
