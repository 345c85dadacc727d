"""The hardware emulator (design §8): the MinIMU-9 v2 sensors, the fields around them,
the vehicles and their yaw control, and the AQopter firmware running the thesis filter —
one seeded scenario per experiment of the thesis, with ground truth.

>>> from yawtune.emulator import emulate, list_scenarios
>>> log = emulate("static_magnet", seed=1)       # a Log with truth columns and sidecar meta
>>> [s.name for s in list_scenarios()][:3]
['gyro_drift', 'motor_noise', 'noise_mean_filter']
"""

from .._lazy import lazy_getattr

# the engine (pandas, numba) loads with the first emulation: `yawtune scenarios` needs only the scenarios
_PUBLIC = {"SCENARIOS": ".scenarios", "Scenario": ".scenarios", "emulate": ".engine", "get_scenario": ".scenarios",
           "list_scenarios": ".scenarios", "write_all": ".engine", "write_log": ".engine"}
__all__ = list(_PUBLIC)


__getattr__ = lazy_getattr(__name__, _PUBLIC, globals())
