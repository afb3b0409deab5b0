"""The bridge's start hold (parameter `wait_for_start`): sample 0 is held until `/sim/start`
(latched Bool) says true and every subscriber the bridge has discovered on its outputs is
matched, or after `start_timeout_s` of wall time, with a warning.

Why: DDS matches a recorder's readers one by one, and a sample sent in between reached only
some of them (a lockstep bag with a /clock without its joint states; a realtime bag lost its
first 1-2 s). The process launcher publishes `/sim/start` once the graph is up; the composed
launcher calls `SimBridge.request_start()`. While holding, realtime re-sends sample 0 (time at 0)
and lockstep sends nothing.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from rclpy.clock import Clock, ClockType


class StartHold:
    """Polls every `poll_s` (wall) until the start; then calls `on_start()` once."""

    def __init__(self, node, publishers: Callable[[], list], timeout_s: float, poll_s: float,
                 on_start: Callable[[], None], while_holding: Callable[[], None] | None = None):
        self.node = node
        self.publishers = publishers
        self.timeout_s = timeout_s
        self.on_start = on_start
        self.while_holding = while_holding
        self.requested = False
        self.since = time.monotonic()
        self._timer = node.create_timer(poll_s, self._poll,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))

    @property
    def holding(self) -> bool:
        return self._timer is not None

    def request(self) -> None:
        """`/sim/start` is true: start once every discovered subscriber is matched."""
        self.requested = True

    def unmatched(self) -> list[str]:
        """Output topics with a discovered subscriber that is not yet matched."""
        return [p.topic_name for p in self.publishers()
                if p.get_subscription_count() < self.node.count_subscribers(p.topic_name)]

    def _poll(self) -> None:
        if self._timer is None:
            return
        if time.monotonic() - self.since > self.timeout_s:
            self.node.get_logger().warning(
                "starting after start_timeout_s without "
                + ("/sim/start" if not self.requested else
                   f"every subscriber matched: {', '.join(self.unmatched())}"))
            return self._start()
        if self.requested and not self.unmatched():
            return self._start()
        if self.while_holding is not None:
            self.while_holding()

    def _start(self) -> None:
        self._timer.cancel()
        self.node.destroy_timer(self._timer)
        self._timer = None
        self.node.get_logger().info(f"start: simulated time runs (waited "
                                    f"{time.monotonic() - self.since:.2f} s)")
        self.on_start()
