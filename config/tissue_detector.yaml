# tissue_detector parameters (spas_control/nodes/tissue_detector.py), one node per arm in its
# namespace: `tissue_detector --ros-args -r __ns:=/arm1 --params-file <this file>`.
#
# model_file: the circular HMM λ = (A, B, π) written by `spas-train-hmm BAG… -o FILE`; a
#   relative path is taken under the package's config/ directory. tissue_hmm.yaml is the
#   shipped model (read its PROVENANCE header: trained on simulated bags, spas-tissue-dataset).
#   A missing, malformed or wrong-shape file stops the node with exit code 2.
# window: n of eq. (5), the previous observations of the Viterbi window (10 = 150 ms).
# prior: pi (eq. 5 literally: every window starts in S1) or filtered (the window's first state
#   forward-filtered from the observations that left it).
# decoder: redecode (the window decoded anew at each sample; cost linear in window) or
#   incremental (amortised cost independent of window, for long windows; equal up to rounding,
#   so not bit-identical to redecode).
# F_min_n, F_max_n, v_min_m_s: the Table II thresholds (the shipped model's: F_min 0.5 N, lowered
#   from the paper's 1 N for a shorter onset latency, docs/tissue_detection.md; F_max 2 N). They must
#   equal the model file's `quantizer` (the node refuses to start otherwise): a model is
#   trained for one quantizer; retrain with spas-train-hmm --F-min-n … to change them.
# still_force: the force of Table II's "no movement" class: total (F_t, as printed) or axial
#   (F_v, the shipped model's: a still instrument under abdominal force is not "touching").
# tip_velocity: jacobian (J_P(q)·qdot of the sample) or difference (FK finite difference);
#   must match the model's provenance.features.tip_velocity.
# mode: lockstep (reliable QoS) or realtime (best effort), as the bridge.
/arm1/tissue_detector:
  ros__parameters:
    platform_file: ""  # the robot description (empty: $SPAS_PLATFORM, else config/platform.yaml)
    arm: 1
    mode: lockstep
    model_file: tissue_hmm.yaml
    window: 10
    prior: pi
    decoder: redecode
    F_min_n: 0.5
    F_max_n: 2.0
    v_min_m_s: 0.005
    still_force: axial
    tip_velocity: jacobian
/arm2/tissue_detector:
  ros__parameters:
    platform_file: ""  # the robot description (empty: $SPAS_PLATFORM, else config/platform.yaml)
    arm: 2
    mode: lockstep
    model_file: tissue_hmm.yaml
    window: 10
    prior: pi
    decoder: redecode
    F_min_n: 0.5
    F_max_n: 2.0
    v_min_m_s: 0.005
    still_force: axial
    tip_velocity: jacobian
