# A virtual master's script for spas-teleop --script (spas_control/tools/teleop.py): master 2
# drives arm 2 down onto the tissue, palpates twice and retracts; play it beside a run whose
# arm 2 is teleoperated (the teleoperation node with motion_scale 0.3, device = world axes).
#
# Units: time s (simulated, from the run's start), position m in the device's base frame
# master2_base (z up), roll rad. Positions are linear between waypoints; the clutch switches at
# a waypoint's time. Only displacements count: the tip is where it was when the clutch closed.
# At scale 0.3 the stylus's -50 mm is 15 mm of tip straight down (world -z), towards a tissue
# surface ~5-25 mm below arm 2's start tip (config/experiments/grasp.yaml: 0.110 m below the
# fulcrum); the extra -20 mm of each press is 6 mm of tip, ~3 mm into 500 N/m tissue past first
# contact (~1.5 N). Tune approach and press depth against the scenario's tissue depth.
# Stylus speeds stay below 50 mm/s (tip 15 mm/s < the 50 mm/s limit) and far below the 10 mm
# per cycle jump limit.
master: 2
frame_id: master2_base
waypoints:
  - {time: 0.0, position: [0.0, 0.0, 0.0], clutch: false}    # hold while the estimate settles
  - {time: 0.5, position: [0.0, 0.0, 0.0], clutch: true}     # clutch closes: anchor, no motion
  - {time: 2.0, position: [0.0, 0.0, -0.050], clutch: true}  # approach: tip 15 mm down
  - {time: 3.0, position: [0.0, 0.0, -0.070], clutch: true}  # palpate 1: press
  - {time: 3.5, position: [0.0, 0.0, -0.050], clutch: true}  #   release
  - {time: 4.5, position: [0.0, 0.0, -0.070], clutch: true}  # palpate 2: press
  - {time: 5.0, position: [0.0, 0.0, -0.050], clutch: true}  #   release
  - {time: 6.5, position: [0.0, 0.0, 0.0], clutch: true}     # retract to the start
  - {time: 7.0, position: [0.0, 0.0, 0.0], clutch: false}    # clutch opens: the tip holds
