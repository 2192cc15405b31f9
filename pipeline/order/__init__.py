"""Speed and angle: shaft speed from a tach, a speed channel or the signal itself, angle-domain
resampling (computed order tracking), windows in revolutions, order spectra and the time-synchronous average.

Speed is always the input-shaft speed in Hz; angle is the input-shaft angle in revolutions;
orders are cycles per input-shaft revolution.
"""
from ._resample import order_track
from ._spectra import envelope_order_spectrum, order_spectrum, time_synchronous_average
from ._speed import angle_from_speed, angle_from_tach, estimate_speed, speed_from_tach
from ._level import remove_level_drift, revolution_rms
from ._windows import LEVEL_DRIFT, SPEED_SOURCES, angle_windows

__all__ = [
    "speed_from_tach",
    "angle_from_tach",
    "angle_from_speed",
    "estimate_speed",
    "order_track",
    "order_spectrum",
    "envelope_order_spectrum",
    "time_synchronous_average",
    "angle_windows",
    "revolution_rms",
    "remove_level_drift",
]
