"""Controllers and allocation: discrete PID, cascades, and the mixer."""
