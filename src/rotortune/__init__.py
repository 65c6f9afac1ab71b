"""rotortune: pre-flight PID tuning for multirotors with heterogeneous propulsion."""

__version__ = "0.1.0"
