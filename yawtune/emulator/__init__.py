"""The hardware emulator (SPEC §8): the MinIMU-9 v2 sensors, the fields around them,
the vehicles and their yaw control, and the AQopter firmware running the thesis filter —
one seeded scenario per experiment of the thesis, with ground truth.

>>> from yawtune.emulator import emulate, list_scenarios
>>> log = emulate("static_magnet", seed=1)       # a Log with truth columns and sidecar meta
>>> [s.name for s in list_scenarios()][:3]
['gyro_drift', 'motor_noise', 'noise_mean_filter']
"""

from .engine import emulate, write_all, write_log
from .scenarios import SCENARIOS, Scenario, get_scenario, list_scenarios

__all__ = ["SCENARIOS", "Scenario", "emulate", "get_scenario", "list_scenarios", "write_all", "write_log"]
