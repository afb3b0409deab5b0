"""Stamps and durations between `builtin_interfaces` and integer nanoseconds (exact, where float
seconds are not). A `stamp` argument is integer ns, a `builtin_interfaces/Time` (copied, so an
output can carry its input sample's stamp) or an object with an integer `nanoseconds` attribute
(`rclpy.time.Time`).
"""

from math import isfinite
from numbers import Integral

from builtin_interfaces.msg import Duration, Time
from std_msgs.msg import Header

from spas_msgs_py.checks import check_frame_id, nonfinite_name

NS_PER_S = 1_000_000_000
_MAX_SEC = 2**31 - 1  # builtin_interfaces/Time.sec is int32


def stamp_to_msg(stamp) -> Time:
    """builtin_interfaces/Time from integer nanoseconds >= 0, a Time, or `rclpy.time.Time`."""
    sec, nanosec = stamp_parts(stamp)
    return Time(sec=sec, nanosec=nanosec)


def stamp_parts(stamp) -> tuple[int, int]:
    if isinstance(stamp, Time):
        return stamp.sec, stamp.nanosec
    ns = getattr(stamp, "nanoseconds", stamp)
    if isinstance(ns, bool) or not isinstance(ns, Integral):
        raise ValueError(
            f"stamp: expected integer nanoseconds or builtin_interfaces/Time, "
            f"got {type(stamp).__name__}")
    sec, nanosec = divmod(int(ns), NS_PER_S)
    if not 0 <= sec <= _MAX_SEC:
        raise ValueError(f"stamp: {int(ns)} ns is outside [0, {_MAX_SEC}] s")
    return sec, nanosec


def stamp_from_msg(stamp: Time, field: str = "stamp") -> int:
    """Integer nanoseconds of a builtin_interfaces/Time."""
    if not 0 <= stamp.nanosec < NS_PER_S:
        raise ValueError(f"{field}.nanosec: {stamp.nanosec} is not in [0, 1e9)")
    return stamp.sec * NS_PER_S + stamp.nanosec


def stamp_to_seconds(stamp: Time) -> float:
    """Seconds of a builtin_interfaces/Time (for plots; compare stamps as integers)."""
    return stamp_from_msg(stamp) / NS_PER_S


def duration_to_msg(seconds: float, field: str = "duration") -> Duration:
    """builtin_interfaces/Duration of `seconds` >= 0, rounded to the nanosecond."""
    try:
        seconds = float(seconds)
    except (TypeError, ValueError):
        raise ValueError(f"{field}: expected seconds, got {type(seconds).__name__}") from None
    if not isfinite(seconds):
        raise ValueError(f"{field} is {nonfinite_name(seconds)}")
    if seconds < 0:
        raise ValueError(f"{field}: {seconds} s is negative")
    sec, nanosec = divmod(round(seconds * NS_PER_S), NS_PER_S)
    if sec > _MAX_SEC:
        raise ValueError(f"{field}: {seconds} s is beyond {_MAX_SEC} s")
    return Duration(sec=sec, nanosec=nanosec)


def duration_to_seconds(duration: Duration, field: str = "duration") -> float:
    """Seconds of a builtin_interfaces/Duration (exact to the nanosecond, then rounded once)."""
    if not 0 <= duration.nanosec < NS_PER_S:
        raise ValueError(f"{field}.nanosec: {duration.nanosec} is not in [0, 1e9)")
    return (duration.sec * NS_PER_S + duration.nanosec) / NS_PER_S


def fill_header(header: Header, frame_id: str, stamp, field: str) -> None:
    """Set a message's header in place (cheaper than building a new Header)."""
    header.stamp.sec, header.stamp.nanosec = stamp_parts(stamp)
    header.frame_id = check_frame_id(frame_id, field)
