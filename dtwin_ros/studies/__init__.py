"""Design studies: rides, per-ride metrics, range to cut-off, performance."""
