# A virtual master's script for spas-teleop --script (spas_control/tools/teleop.py): master 2
# drives arm 2 down onto the tissue, palpates twice and retracts; play it beside a run whose
# arm 2 is teleoperated (the teleoperation node with motion_scale 0.3, device = world axes).
#
# Units: time s (simulated, from the run's start), position m in the device's base frame
# master2_base (z up), roll rad. Positions are linear between waypoints; the clutch switches at
# a waypoint's time. Only displacements count: the tip is where it was when the clutch closed.
# Geometry of config/experiments/push.yaml and grasp.yaml: arm 2's tip starts ~5 mm above the
# tissue surface (0.110 m below the fulcrum, 500 N/m). At scale 0.3 the stylus's -15 mm is
# 4.5 mm of tip straight down (world -z): just above the surface; each press to -26 mm is
# 7.8 mm of tip, ~3 mm into the tissue (~1.5 N). Each press takes 0.15 s (tip 22 mm/s): the
# tissue detector, trained on the scenarios' insertions, missed half of a 0.5 s press, and the
# estimator then fused arm 2's tip-loaded measurement (the estimate jumped mm per cycle and the
# arm shook); it catches this one. Tune the depths against another scenario's tissue depth.
# Stylus steps stay far below the 10 mm per cycle jump limit (1.1 mm at most) and the tip below
# its 50 mm/s limit.
master: 2
frame_id: master2_base
waypoints:
  - {time: 0.0, position: [0.0, 0.0, 0.0], clutch: false}     # hold while the estimate settles
  - {time: 0.5, position: [0.0, 0.0, 0.0], clutch: true}      # clutch closes: anchor, no motion
  - {time: 1.5, position: [0.0, 0.0, -0.015], clutch: true}   # approach: tip 4.5 mm down
  - {time: 1.65, position: [0.0, 0.0, -0.026], clutch: true}  # palpate 1: press
  - {time: 2.4, position: [0.0, 0.0, -0.026], clutch: true}   #   hold
  - {time: 2.9, position: [0.0, 0.0, -0.015], clutch: true}   #   release
  - {time: 3.05, position: [0.0, 0.0, -0.026], clutch: true}  # palpate 2: press
  - {time: 3.8, position: [0.0, 0.0, -0.026], clutch: true}   #   hold
  - {time: 4.3, position: [0.0, 0.0, -0.015], clutch: true}   #   release
  - {time: 5.3, position: [0.0, 0.0, 0.0], clutch: true}      # retract to the start
  - {time: 5.6, position: [0.0, 0.0, 0.0], clutch: false}     # clutch opens: the tip holds
