# PROVENANCE: trained on 12 SIMULATED bags (PyBullet scene, lockstep, composed) of grasp, push and free_motion written by 'spas-tissue-dataset generate /tmp/spas-tissue' (parameter draws in spas_control/tools/tissue_dataset.py TRAIN); held-out evaluation: 'spas-tissue-dataset evaluate /tmp/spas-tissue --model config/tissue_hmm.yaml'. Regenerate: spas-tissue-dataset generate /tmp/spas-tissue && spas-tissue-dataset train /tmp/spas-tissue -o config/tissue_hmm.yaml -- --F-min-n 0.5 --k 1 --anchor 30
# regenerate: spas-train-hmm /tmp/spas-tissue/train/free_motion_s109 /tmp/spas-tissue/train/free_motion_s110 /tmp/spas-tissue/train/free_motion_s111 /tmp/spas-tissue/train/free_motion_s112 /tmp/spas-tissue/train/grasp_s101 /tmp/spas-tissue/train/grasp_s102 /tmp/spas-tissue/train/grasp_s103 /tmp/spas-tissue/train/grasp_s104 /tmp/spas-tissue/train/push_s105 /tmp/spas-tissue/train/push_s106 /tmp/spas-tissue/train/push_s107 /tmp/spas-tissue/train/push_s108 -o config/tissue_hmm.yaml --note 'trained on 12 SIMULATED bags (PyBullet scene, lockstep, composed) of grasp, push and free_motion written by '"'"'spas-tissue-dataset generate /tmp/spas-tissue'"'"' (parameter draws in spas_control/tools/tissue_dataset.py TRAIN); held-out evaluation: '"'"'spas-tissue-dataset evaluate /tmp/spas-tissue --model config/tissue_hmm.yaml'"'"'. Regenerate: spas-tissue-dataset generate /tmp/spas-tissue && spas-tissue-dataset train /tmp/spas-tissue -o config/tissue_hmm.yaml -- --F-min-n 0.5 --k 1 --anchor 30' --F-min-n 0.5 --k 1 --anchor 30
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
- [0.9988202351248257, 0.0011797648751743584, 0.0, 0.0]
- [0.0, 0.007461066263516966, 0.992538933736483, 0.0]
- [0.0, 0.0, 0.9907627152962707, 0.009237284703729372]
- [0.9926657595943938, 0.0, 0.0, 0.00733424040560618]
B:
- [0.2124038904198602, 4.413579674600082e-06, 4.413582495028301e-06, 0.018201602575000867, 0.054270443728267635, 0.0811392486895114, 0.5039160451117295, 0.06013118711063554, 0.06991992801387813, 4.4136092727786996e-06, 4.4135796742043e-06]
- [0.9347774609458058, 0.0036046106059599518, 0.003686439497258676, 0.003604610954872478, 0.03201212569760031, 0.0036046353117164327, 0.0036051013029165272, 0.004290267240887003, 0.0036055270217647127, 0.0036046106012028838, 0.003604610820015185]
- [0.06981277134383776, 0.2541714220659545, 0.2345373329478278, 3.5184309411228213e-05, 3.545116052165214e-05, 3.518430658782771e-05, 3.518430631695588e-05, 0.4325389178065992, 3.518431171260184e-05, 0.004365329200226208, 0.004398038241004276]
- [0.9452275490018476, 0.0036586353087295115, 0.003705177820796523, 0.00365819741221283, 0.01781373509282275, 0.003658205483661003, 0.0036582024576285715, 0.004244841267749706, 0.0036582480928331914, 0.007059010762555776, 0.003658197299162509]
quantizer: {F_min_n: 0.5, F_max_n: 2.0, v_min_m_s: 0.005}
provenance:
  trained_by: spas-train-hmm
  command: 'spas-train-hmm /tmp/spas-tissue/train/free_motion_s109 /tmp/spas-tissue/train/free_motion_s110 /tmp/spas-tissue/train/free_motion_s111 /tmp/spas-tissue/train/free_motion_s112 /tmp/spas-tissue/train/grasp_s101 /tmp/spas-tissue/train/grasp_s102 /tmp/spas-tissue/train/grasp_s103 /tmp/spas-tissue/train/grasp_s104 /tmp/spas-tissue/train/push_s105 /tmp/spas-tissue/train/push_s106 /tmp/spas-tissue/train/push_s107 /tmp/spas-tissue/train/push_s108 -o config/tissue_hmm.yaml --note ''trained on 12 SIMULATED bags (PyBullet scene, lockstep, composed) of grasp, push and free_motion written by ''"''"''spas-tissue-dataset generate /tmp/spas-tissue''"''"'' (parameter draws in spas_control/tools/tissue_dataset.py TRAIN); held-out evaluation: ''"''"''spas-tissue-dataset evaluate /tmp/spas-tissue --model config/tissue_hmm.yaml''"''"''. Regenerate: spas-tissue-dataset generate /tmp/spas-tissue && spas-tissue-dataset train /tmp/spas-tissue -o config/tissue_hmm.yaml -- --F-min-n 0.5 --k 1 --anchor
    30'' --F-min-n 0.5 --k 1 --anchor 30'
  note: 'trained on 12 SIMULATED bags (PyBullet scene, lockstep, composed) of grasp, push and free_motion written by ''spas-tissue-dataset generate /tmp/spas-tissue'' (parameter draws in spas_control/tools/tissue_dataset.py TRAIN); held-out evaluation: ''spas-tissue-dataset evaluate /tmp/spas-tissue --model config/tissue_hmm.yaml''. Regenerate: spas-tissue-dataset generate /tmp/spas-tissue && spas-tissue-dataset train /tmp/spas-tissue -o config/tissue_hmm.yaml -- --F-min-n 0.5 --k 1 --anchor 30'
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
  training: {n_sequences: 24, n_frames: 8242, baum_welch_iterations: 3, converged: true, final_log_likelihood: -11220.91994225149, smoothing: 1.0, tol: 0.001}
  replay_on_training_data: {window: 10, prior: pi, touching_f1_mean: 0.6457131941350484, onset_delay_ms_median: 37.50000000000001, release_delay_ms_median: 15.000000000000002}
