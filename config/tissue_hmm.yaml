# PROVENANCE: trained on 12 SIMULATED bags (PyBullet scene, lockstep, composed) of grasp, push and free_motion written by 'spas-tissue-dataset generate /tmp/spas-tissue' (parameter draws in spas_control/tools/tissue_dataset.py TRAIN); held-out evaluation: 'spas-tissue-dataset evaluate /tmp/spas-tissue --model config/tissue_hmm.yaml'. Regenerate: spas-tissue-dataset generate /tmp/spas-tissue && spas-tissue-dataset train /tmp/spas-tissue -o config/tissue_hmm.yaml -- --F-min-n 0.5 --k 1 --anchor 30 --still-force axial
# regenerate: spas-train-hmm /tmp/spas-tissue/train/free_motion_s109 /tmp/spas-tissue/train/free_motion_s110 /tmp/spas-tissue/train/free_motion_s111 /tmp/spas-tissue/train/free_motion_s112 /tmp/spas-tissue/train/grasp_s101 /tmp/spas-tissue/train/grasp_s102 /tmp/spas-tissue/train/grasp_s103 /tmp/spas-tissue/train/grasp_s104 /tmp/spas-tissue/train/push_s105 /tmp/spas-tissue/train/push_s106 /tmp/spas-tissue/train/push_s107 /tmp/spas-tissue/train/push_s108 -o config/tissue_hmm.yaml --note 'trained on 12 SIMULATED bags (PyBullet scene, lockstep, composed) of grasp, push and free_motion written by '"'"'spas-tissue-dataset generate /tmp/spas-tissue'"'"' (parameter draws in spas_control/tools/tissue_dataset.py TRAIN); held-out evaluation: '"'"'spas-tissue-dataset evaluate /tmp/spas-tissue --model config/tissue_hmm.yaml'"'"'. Regenerate: spas-tissue-dataset generate /tmp/spas-tissue && spas-tissue-dataset train /tmp/spas-tissue -o config/tissue_hmm.yaml -- --F-min-n 0.5 --k 1 --anchor 30 --still-force axial' --F-min-n 0.5 --k 1 --anchor 30 --still-force axial
# spas tissue-interaction HMM (circular_4_state), section III of the paper.
# A[i][j] = P(state j at k+1 | state i at k), rows/columns in 'states' order;
# B[i][m] = P(symbol m | state i), columns in 'symbols' (Table II) order.
format: spas.tissue_hmm
version: 1
kind: circular_4_state
states: [NT, NTT, TT, NNTT]
symbols: [V, Vf+, Vf-, H, Hf+, Hf-, Q, Qf+, Qf-, O, C]
pi: [1.0, 0.0, 0.0, 0.0]
A:
- [0.9988940097964206, 0.0011059902035793906, 0.0, 0.0]
- [0.0, 0.005070942664993299, 0.9949290573350067, 0.0]
- [0.0, 0.0, 0.9910463065401978, 0.008953693459802289]
- [0.9949321673508883, 0.0, 0.0, 0.005067832649111667]
B:
- [0.21205926903845349, 4.404093274462778e-06, 4.404096087926732e-06, 0.018162480660789262, 0.054205579972688565, 0.08096485071071848, 0.6345813950249983, 4.404093274102737e-06, 4.404093274352908e-06, 4.404123166977015e-06, 4.404093274139199e-06]
- [0.961535022536433, 0.0038377303591521994, 0.003924736371380486, 0.0038377307552213036, 0.0038377431292465815, 0.003837755911236816, 0.0038383595004384255, 0.0038377303591719957, 0.003837730359388176, 0.0038377303591273925, 0.003837730359203675]
- [0.07067615742289016, 0.25833800263764073, 0.23838206141258486, 3.5761078610650946e-05, 3.5761076047180785e-05, 3.576107554199719e-05, 3.576107529118235e-05, 0.2993559581798694, 0.12419821320733816, 0.004436428468821533, 0.004470134365364214]
- [0.9579564228183738, 0.00383802393107089, 0.0038863858014672875, 0.0038377446950528097, 0.0038377699375371018, 0.0038377528903346834, 0.0038377584751715754, 0.0038377443055181574, 0.0038377443057336495, 0.0074549085341916775, 0.0038377443055482266]
quantizer: {F_min_n: 0.5, F_max_n: 2.0, v_min_m_s: 0.005, still_force: axial}
provenance:
  trained_by: spas-train-hmm
  command: 'spas-train-hmm /tmp/spas-tissue/train/free_motion_s109 /tmp/spas-tissue/train/free_motion_s110 /tmp/spas-tissue/train/free_motion_s111 /tmp/spas-tissue/train/free_motion_s112 /tmp/spas-tissue/train/grasp_s101 /tmp/spas-tissue/train/grasp_s102 /tmp/spas-tissue/train/grasp_s103 /tmp/spas-tissue/train/grasp_s104 /tmp/spas-tissue/train/push_s105 /tmp/spas-tissue/train/push_s106 /tmp/spas-tissue/train/push_s107 /tmp/spas-tissue/train/push_s108 -o config/tissue_hmm.yaml --note ''trained on 12 SIMULATED bags (PyBullet scene, lockstep, composed) of grasp, push and free_motion written by ''"''"''spas-tissue-dataset generate /tmp/spas-tissue''"''"'' (parameter draws in spas_control/tools/tissue_dataset.py TRAIN); held-out evaluation: ''"''"''spas-tissue-dataset evaluate /tmp/spas-tissue --model config/tissue_hmm.yaml''"''"''. Regenerate: spas-tissue-dataset generate /tmp/spas-tissue && spas-tissue-dataset train /tmp/spas-tissue -o config/tissue_hmm.yaml -- --F-min-n 0.5 --k 1 --anchor
    30 --still-force axial'' --F-min-n 0.5 --k 1 --anchor 30 --still-force axial'
  note: 'trained on 12 SIMULATED bags (PyBullet scene, lockstep, composed) of grasp, push and free_motion written by ''spas-tissue-dataset generate /tmp/spas-tissue'' (parameter draws in spas_control/tools/tissue_dataset.py TRAIN); held-out evaluation: ''spas-tissue-dataset evaluate /tmp/spas-tissue --model config/tissue_hmm.yaml''. Regenerate: spas-tissue-dataset generate /tmp/spas-tissue && spas-tissue-dataset train /tmp/spas-tissue -o config/tissue_hmm.yaml -- --F-min-n 0.5 --k 1 --anchor 30 --still-force axial'
  bags:
  - bag: free_motion_s109
    path: /tmp/spas-tissue/train/free_motion_s109
    scenario: free_motion
    seed: 109
    arms:
      arm1: {samples: 539, contact_cycles: 0}
      arm2: {samples: 539, contact_cycles: 0}
  - bag: free_motion_s110
    path: /tmp/spas-tissue/train/free_motion_s110
    scenario: free_motion
    seed: 110
    arms:
      arm1: {samples: 422, contact_cycles: 0}
      arm2: {samples: 422, contact_cycles: 0}
  - bag: free_motion_s111
    path: /tmp/spas-tissue/train/free_motion_s111
    scenario: free_motion
    seed: 111
    arms:
      arm1: {samples: 419, contact_cycles: 0}
      arm2: {samples: 419, contact_cycles: 0}
  - bag: free_motion_s112
    path: /tmp/spas-tissue/train/free_motion_s112
    scenario: free_motion
    seed: 112
    arms:
      arm1: {samples: 406, contact_cycles: 0}
      arm2: {samples: 406, contact_cycles: 0}
  - bag: grasp_s101
    path: /tmp/spas-tissue/train/grasp_s101
    scenario: grasp
    seed: 101
    arms:
      arm1: {samples: 301, contact_cycles: 0}
      arm2: {samples: 301, contact_cycles: 124}
  - bag: grasp_s102
    path: /tmp/spas-tissue/train/grasp_s102
    scenario: grasp
    seed: 102
    arms:
      arm1: {samples: 319, contact_cycles: 0}
      arm2: {samples: 319, contact_cycles: 141}
  - bag: grasp_s103
    path: /tmp/spas-tissue/train/grasp_s103
    scenario: grasp
    seed: 103
    arms:
      arm1: {samples: 262, contact_cycles: 0}
      arm2: {samples: 262, contact_cycles: 94}
  - bag: grasp_s104
    path: /tmp/spas-tissue/train/grasp_s104
    scenario: grasp
    seed: 104
    arms:
      arm1: {samples: 288, contact_cycles: 0}
      arm2: {samples: 288, contact_cycles: 103}
  - bag: push_s105
    path: /tmp/spas-tissue/train/push_s105
    scenario: push
    seed: 105
    arms:
      arm1: {samples: 281, contact_cycles: 0}
      arm2: {samples: 281, contact_cycles: 89}
  - bag: push_s106
    path: /tmp/spas-tissue/train/push_s106
    scenario: push
    seed: 106
    arms:
      arm1: {samples: 284, contact_cycles: 0}
      arm2: {samples: 284, contact_cycles: 91}
  - bag: push_s107
    path: /tmp/spas-tissue/train/push_s107
    scenario: push
    seed: 107
    arms:
      arm1: {samples: 256, contact_cycles: 0}
      arm2: {samples: 256, contact_cycles: 94}
  - bag: push_s108
    path: /tmp/spas-tissue/train/push_s108
    scenario: push
    seed: 108
    arms:
      arm1: {samples: 344, contact_cycles: 0}
      arm2: {samples: 344, contact_cycles: 167}
  labels: {source: /sim/armN/tip_contact, k: 1}
  settings: {anchor: 30.0, smoothing: 1.0, n_iter: 100, tol: 0.001}
  features: {tip_velocity: jacobian, gripper_threshold: 0.5}
  training: {n_sequences: 24, n_frames: 8242, baum_welch_iterations: 3, converged: true, final_log_likelihood: -9154.408018894068, smoothing: 1.0, tol: 0.001}
  replay_on_training_data: {window: 10, prior: pi, touching_f1_mean: 0.9685697912025728, onset_delay_ms_median: 37.50000000000001, release_delay_ms_median: 15.000000000000002}
