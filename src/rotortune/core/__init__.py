"""The lowest layer: errors, units, atomic files, YAML, text tables, run manifests."""
