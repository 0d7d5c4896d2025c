"""Design studies (issue #13): rides, per-ride metrics, range to cut-off, performance."""
