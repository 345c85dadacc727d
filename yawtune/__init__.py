"""yawtune — replay, score, tune and emulate the AQopter18 magnetic yaw-drift filter."""

__version__ = "0.1.0"
