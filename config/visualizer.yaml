# visualizer parameters (spas_control/nodes/visualizer.py): the run's 3D scene on /spas/markers
# (visualization_msgs/MarkerArray, frame world) for Foxglove or RViz, a consumer only.
#   visualizer --ros-args --params-file <this file>
# spas-launch runs it with `--set visualizer.enabled=true` (off by default); the markers, their
# namespaces, colours and scales, and how to open a bag in Foxglove or RViz: docs/visualization.md.
#
# arm_count: arms drawn (/arm1 ... /armN). mode: lockstep or realtime, as the bridge (the QoS of
#   /spas/markers: reliable in both, transient local in lockstep); inputs are best effort.
# rate_hz: markers per second of SIMULATED time (published on the first sample on or past each
#   multiple of 1/rate_hz; 15 Hz at the 15 ms cycle: every 4th or 5th sample).
# lifetime_s: every marker's lifetime (a viewer drops the scene this long after the node stopped).
# force_scale_m_per_n: arrow length per newton (0.02: 1 N is a 2 cm arrow); min_force_n: no arrow
#   (nor label) below it.
# covariance_sigmas: the fulcrum estimate's ellipsoid has semi-axes covariance_sigmas*sqrt(λ_i)
#   along the covariance's eigenvectors (3: the 3-sigma ellipsoid).
# tissue_enabled, tissue_depth_m: the simulator's tissue.enabled and tissue.depth (spas-launch
#   sets them from the scenario): the surface is drawn tissue_depth_m below the first true
#   fulcrum (/sim/fulcrum), world -z; without /sim/fulcrum no surface is drawn.
# The other sizes are in m.
/visualizer:
  ros__parameters:
    platform_file: ""  # the robot description (empty: $SPAS_PLATFORM, else config/platform.yaml)
    arm_count: 2
    mode: lockstep
    rate_hz: 15.0
    lifetime_s: 0.5
    force_scale_m_per_n: 0.02
    min_force_n: 0.02
    covariance_sigmas: 3.0
    link_width_m: 0.03
    joint_diameter_m: 0.045
    tip_diameter_m: 0.012
    fulcrum_diameter_m: 0.01
    port_radius_m: 0.04
    port_thickness_m: 0.01
    tissue_enabled: false
    tissue_depth_m: 0.15
    tissue_half_size_m: 0.12
    text_height_m: 0.015
