# Master 2 of config/experiments/teleop_bimanual.yaml (spas-teleop --script): palpates the
# tissue with arm 2 while master 1 brings arm 1 down (one arm touching), presses again while
# arm 1 presses (both touching), releases before arm 1 does (one touching again) and retracts.
# Geometry and depths as in palpate_master.yaml (tip ~5 mm above the surface at the start;
# -15 mm of stylus = just above it, -26 mm = ~3 mm into it, ~1.5 N; presses of 0.15 s).
master: 2
frame_id: master2_base
waypoints:
  - {time: 0.0, position: [0.0, 0.0, 0.0], clutch: false}     # hold while the estimate settles
  - {time: 0.5, position: [0.0, 0.0, 0.0], clutch: true}      # clutch closes: anchor
  - {time: 1.5, position: [0.0, 0.0, -0.015], clutch: true}   # approach
  - {time: 1.65, position: [0.0, 0.0, -0.026], clutch: true}  # press 1 (arm 1 still free)
  - {time: 2.4, position: [0.0, 0.0, -0.026], clutch: true}   #   hold
  - {time: 2.9, position: [0.0, 0.0, -0.015], clutch: true}   #   release
  - {time: 4.1, position: [0.0, 0.0, -0.015], clutch: true}
  - {time: 4.25, position: [0.0, 0.0, -0.026], clutch: true}  # press 2 (arm 1 pressing)
  - {time: 4.8, position: [0.0, 0.0, -0.026], clutch: true}   #   hold
  - {time: 5.1, position: [0.0, 0.0, -0.015], clutch: true}   #   release (arm 1 still in)
  - {time: 6.1, position: [0.0, 0.0, 0.0], clutch: true}      # retract to the start
  - {time: 6.4, position: [0.0, 0.0, 0.0], clutch: false}     # clutch opens
