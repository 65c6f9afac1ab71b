"""Tuning: costs of a run, bounded global search with polish, robust scoring, margins, and
the sequential procedure (axis rate then angle loops, stand, merged refinement)."""
