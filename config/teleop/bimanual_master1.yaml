# Master 1 of config/experiments/teleop_bimanual.yaml (spas-teleop --script): drives arm 1 down
# onto the tissue, presses once while master 2 presses too, and lifts. Units and frames as in
# palpate_master.yaml (s, m in master1_base = world axes, scale 0.3 in the node).
#
# Arm 1's tip starts 38 mm above the tissue (0.072 m below the fulcrum, the surface 0.110 m):
# more than one stylus stroke. So the script indexes as a surgeon does with a small device: two
# strokes down, the clutch opened between them to bring the stylus back (the tip holds while
# open; closing re-anchors). Each 60 mm stroke is 18 mm of tip in 0.8 s (22 mm/s, 1.1 mm of
# stylus per cycle, far below the 10 mm jump limit), the second ending ~2 mm above the surface.
# The press goes along arm 1's shaft (there (-0.43, 0.58, -0.69) in world = device axes): 23 mm
# of stylus, 6.9 mm of tip, ~2.5 mm into the tissue (~1.3 N at 500 N/m), in 0.15 s as in
# palpate_master.yaml. Pressed straight down instead (across this steeper shaft), the tissue
# detector missed the whole contact and the estimator fused arm 1's tip-loaded measurement
# (the estimate 4-6 mm off, both arms shaken).
master: 1
frame_id: master1_base
waypoints:
  - {time: 0.0, position: [0.0, 0.0, 0.0], clutch: false}     # hold while the estimate settles
  - {time: 0.5, position: [0.0, 0.0, 0.0], clutch: true}      # clutch closes: anchor
  - {time: 1.3, position: [0.0, 0.0, -0.060], clutch: false}  # stroke 1: tip 18 mm down; open
  - {time: 1.7, position: [0.0, 0.0, 0.0], clutch: false}     #   stylus back up, tip holds
  - {time: 1.75, position: [0.0, 0.0, 0.0], clutch: true}     #   close: re-anchor
  - {time: 2.55, position: [0.0, 0.0, -0.060], clutch: true}  # stroke 2: ~2 mm above the surface
  - {time: 3.75, position: [0.0, 0.0, -0.060], clutch: true}  #   wait (arm 2 palpated)
  - {time: 3.9, position: [-0.0098, 0.0134, -0.076], clutch: true}  # press along the shaft
  - {time: 5.0, position: [-0.0098, 0.0134, -0.076], clutch: true}  #   hold (master 2 too)
  - {time: 5.3, position: [0.0, 0.0, -0.060], clutch: true}   #   release
  - {time: 6.3, position: [0.0, 0.0, -0.015], clutch: true}   # lift 13.5 mm
  - {time: 6.6, position: [0.0, 0.0, -0.015], clutch: false}  # clutch opens: the tip holds
