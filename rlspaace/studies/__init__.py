"""Studies: several workflow runs side by side. Seeds and random-event evaluation (seeds),
parameter sweeps (sweep), every case of the paper (reproduce), engine benchmarks (bench),
the clairvoyant brake bound (bounds)."""
