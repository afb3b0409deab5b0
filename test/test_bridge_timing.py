"""The bridge's realtime tick timing (spas_sim.bridge_timing): lateness histogram and maximum,
stalls counted and logged, the forensics only behind `debug_stall_forensics`."""

import rclpy.logging
from rclpy.node import Node
from std_msgs.msg import Bool

from spas_sim.bridge_timing import LATE_BINS_MS, TickTiming


def test_lateness_goes_into_the_histogram_bins_and_the_maximum():
    timing = TickTiming(rclpy.logging.get_logger("test_bridge_timing"))
    for late_s in (0.0005, 0.001, 0.004, 0.020, 0.099, 0.250):  # 1, 1, 5, 30, 100, >100 ms bins
        timing.late(late_s)
    assert LATE_BINS_MS == (1, 5, 15, 30, 100)
    assert timing.late_hist == [2, 1, 0, 1, 1, 1]
    assert timing.max_late_s == 0.250
    assert timing.diagnostics() == {"stalls": "0", "max_late_ms": "250.0",
                                    "late_hist": "2 1 0 1 1 1"}
    assert timing.summary().startswith("0 stalls, max tick lateness 250.0 ms; ticks late by (ms) "
                                       "<=1: 2, <=5: 1, <=15: 0, <=30: 1, <=100: 1, >100: 1")


def test_a_stall_is_counted_and_logged_with_forensics_only_when_asked(ros_context, capfd):
    node = Node("timing_probe", context=ros_context)
    got = []
    pub = node.create_publisher(Bool, "/timing_probe", 10)
    node.create_subscription(Bool, "/timing_probe", got.append, 10)
    try:
        for forensics in (False, True):
            timing = TickTiming(rclpy.logging.get_logger(f"timing_{forensics}"), forensics)
            timing.tick_started()
            timing.publish(pub, Bool(data=forensics))
            timing.tick_ended(applied_at=0.0, step_s=0.0)
            timing.stall(0.4, sim_time_s=1.5)
            assert timing.stalls == 1
            err = capfd.readouterr().err
            print(err)
            assert "realtime tick 400 ms late at t = 1.500 s (stall 1)" in err
            assert ("the previous tick took" in err) is forensics
            assert ("slowest single publish" in err and "/timing_probe" in err) is forensics
    finally:
        node.destroy_node()
