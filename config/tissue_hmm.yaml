# PROVENANCE: FIRST MODEL, SYNTHETIC DATA - replace with one trained on simulated bags (issue 5 item 3). Trained on 24 synthetic bags (push, grasp, free_motion; arms 1 and 2; seeds 0-23) written by 'python test/test_train_hmm.py /tmp/spas-hmm-bags': a kinematic replay of the platform's arms with model tissue, grasp and abdominal-wall forces, NOT the PyBullet scene.
# regenerate: spas-train-hmm /tmp/spas-hmm-bags/train/free_motion_seed11_arm2 /tmp/spas-hmm-bags/train/free_motion_seed14_arm1 /tmp/spas-hmm-bags/train/free_motion_seed17_arm2 /tmp/spas-hmm-bags/train/free_motion_seed20_arm1 /tmp/spas-hmm-bags/train/free_motion_seed23_arm2 /tmp/spas-hmm-bags/train/free_motion_seed2_arm1 /tmp/spas-hmm-bags/train/free_motion_seed5_arm2 /tmp/spas-hmm-bags/train/free_motion_seed8_arm1 /tmp/spas-hmm-bags/train/grasp_seed10_arm2 /tmp/spas-hmm-bags/train/grasp_seed13_arm1 /tmp/spas-hmm-bags/train/grasp_seed16_arm2 /tmp/spas-hmm-bags/train/grasp_seed19_arm1 /tmp/spas-hmm-bags/train/grasp_seed1_arm1 /tmp/spas-hmm-bags/train/grasp_seed22_arm2 /tmp/spas-hmm-bags/train/grasp_seed4_arm2 /tmp/spas-hmm-bags/train/grasp_seed7_arm1 /tmp/spas-hmm-bags/train/push_seed0_arm1 /tmp/spas-hmm-bags/train/push_seed12_arm1 /tmp/spas-hmm-bags/train/push_seed15_arm2 /tmp/spas-hmm-bags/train/push_seed18_arm1 /tmp/spas-hmm-bags/train/push_seed21_arm2 /tmp/spas-hmm-bags/train/push_seed3_arm2 /tmp/spas-hmm-bags/train/push_seed6_arm1 /tmp/spas-hmm-bags/train/push_seed9_arm2 -o config/tissue_hmm.yaml --note 'FIRST MODEL, SYNTHETIC DATA - replace with one trained on simulated bags (issue 5 item 3). Trained on 24 synthetic bags (push, grasp, free_motion; arms 1 and 2; seeds 0-23) written by '"'"'python test/test_train_hmm.py /tmp/spas-hmm-bags'"'"': a kinematic replay of the platform'"'"'s arms with model tissue, grasp and abdominal-wall forces, NOT the PyBullet scene.'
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
- [0.9950459066780291, 0.004954093321971029, 0.0, 0.0]
- [0.0, 0.9428033662713261, 0.05719663372867387, 0.0]
- [0.0, 0.0, 0.9734691959694994, 0.02653080403050059]
- [0.07712847545920466, 0.0, 0.0, 0.9228715245407954]
B:
- [0.35882665975753075, 6.024994047163583e-05, 6.0250816686717914e-05, 6.0249940295432356e-05, 0.24684400539038548, 0.09260415823407071, 0.3013034260895085, 6.0249940295462266e-05, 6.024994029670057e-05, 6.025001016311445e-05, 6.0249940295446776e-05]
- [0.9929554682430308, 0.0006956536035667333, 0.0007488032300720507, 0.0006956534053479486, 0.0006956534053562682, 0.0006956534053818674, 0.0007276368860888593, 0.0006956534054602888, 0.0006985077847225864, 0.0006956632256243679, 0.000695653405348055]
- [0.1788754318118663, 0.11530194810620903, 0.16318743603106958, 0.0003237674750676133, 0.00032376747507113004, 0.0003237674750831717, 0.0016188640456480364, 0.394025016931632, 0.13500898802955183, 0.00032668594157025715, 0.01068432667723101]
- [0.9365121356501354, 0.0017543197980224817, 0.024240361551534015, 0.0009360321694210755, 0.0009360321694321709, 0.0009360321694668473, 0.0009942962018665703, 0.0009360328216477818, 0.0009381154777585471, 0.030880609821293765, 0.0009360321694213008]
quantizer: {F_min_n: 1.0, F_max_n: 2.0, v_min_m_s: 0.005}
provenance:
  trained_by: spas-train-hmm
  command: 'spas-train-hmm /tmp/spas-hmm-bags/train/free_motion_seed11_arm2 /tmp/spas-hmm-bags/train/free_motion_seed14_arm1 /tmp/spas-hmm-bags/train/free_motion_seed17_arm2 /tmp/spas-hmm-bags/train/free_motion_seed20_arm1 /tmp/spas-hmm-bags/train/free_motion_seed23_arm2 /tmp/spas-hmm-bags/train/free_motion_seed2_arm1 /tmp/spas-hmm-bags/train/free_motion_seed5_arm2 /tmp/spas-hmm-bags/train/free_motion_seed8_arm1 /tmp/spas-hmm-bags/train/grasp_seed10_arm2 /tmp/spas-hmm-bags/train/grasp_seed13_arm1 /tmp/spas-hmm-bags/train/grasp_seed16_arm2 /tmp/spas-hmm-bags/train/grasp_seed19_arm1 /tmp/spas-hmm-bags/train/grasp_seed1_arm1 /tmp/spas-hmm-bags/train/grasp_seed22_arm2 /tmp/spas-hmm-bags/train/grasp_seed4_arm2 /tmp/spas-hmm-bags/train/grasp_seed7_arm1 /tmp/spas-hmm-bags/train/push_seed0_arm1 /tmp/spas-hmm-bags/train/push_seed12_arm1 /tmp/spas-hmm-bags/train/push_seed15_arm2 /tmp/spas-hmm-bags/train/push_seed18_arm1 /tmp/spas-hmm-bags/train/push_seed21_arm2 /tmp/spas-hmm-bags/train/push_seed3_arm2
    /tmp/spas-hmm-bags/train/push_seed6_arm1 /tmp/spas-hmm-bags/train/push_seed9_arm2 -o config/tissue_hmm.yaml --note ''FIRST MODEL, SYNTHETIC DATA - replace with one trained on simulated bags (issue 5 item 3). Trained on 24 synthetic bags (push, grasp, free_motion; arms 1 and 2; seeds 0-23) written by ''"''"''python test/test_train_hmm.py /tmp/spas-hmm-bags''"''"'': a kinematic replay of the platform''"''"''s arms with model tissue, grasp and abdominal-wall forces, NOT the PyBullet scene.'''
  note: 'FIRST MODEL, SYNTHETIC DATA - replace with one trained on simulated bags (issue 5 item 3). Trained on 24 synthetic bags (push, grasp, free_motion; arms 1 and 2; seeds 0-23) written by ''python test/test_train_hmm.py /tmp/spas-hmm-bags'': a kinematic replay of the platform''s arms with model tissue, grasp and abdominal-wall forces, NOT the PyBullet scene.'
  bags:
  - bag: free_motion_seed11_arm2
    path: /tmp/spas-hmm-bags/train/free_motion_seed11_arm2
    scenario: free_motion
    seed: 11
    arms:
      arm2: {samples: 243, contact_cycles: 0}
  - bag: free_motion_seed14_arm1
    path: /tmp/spas-hmm-bags/train/free_motion_seed14_arm1
    scenario: free_motion
    seed: 14
    arms:
      arm1: {samples: 267, contact_cycles: 0}
  - bag: free_motion_seed17_arm2
    path: /tmp/spas-hmm-bags/train/free_motion_seed17_arm2
    scenario: free_motion
    seed: 17
    arms:
      arm2: {samples: 246, contact_cycles: 0}
  - bag: free_motion_seed20_arm1
    path: /tmp/spas-hmm-bags/train/free_motion_seed20_arm1
    scenario: free_motion
    seed: 20
    arms:
      arm1: {samples: 310, contact_cycles: 0}
  - bag: free_motion_seed23_arm2
    path: /tmp/spas-hmm-bags/train/free_motion_seed23_arm2
    scenario: free_motion
    seed: 23
    arms:
      arm2: {samples: 218, contact_cycles: 0}
  - bag: free_motion_seed2_arm1
    path: /tmp/spas-hmm-bags/train/free_motion_seed2_arm1
    scenario: free_motion
    seed: 2
    arms:
      arm1: {samples: 227, contact_cycles: 0}
  - bag: free_motion_seed5_arm2
    path: /tmp/spas-hmm-bags/train/free_motion_seed5_arm2
    scenario: free_motion
    seed: 5
    arms:
      arm2: {samples: 199, contact_cycles: 0}
  - bag: free_motion_seed8_arm1
    path: /tmp/spas-hmm-bags/train/free_motion_seed8_arm1
    scenario: free_motion
    seed: 8
    arms:
      arm1: {samples: 256, contact_cycles: 0}
  - bag: grasp_seed10_arm2
    path: /tmp/spas-hmm-bags/train/grasp_seed10_arm2
    scenario: grasp
    seed: 10
    arms:
      arm2: {samples: 165, contact_cycles: 44}
  - bag: grasp_seed13_arm1
    path: /tmp/spas-hmm-bags/train/grasp_seed13_arm1
    scenario: grasp
    seed: 13
    arms:
      arm1: {samples: 228, contact_cycles: 62}
  - bag: grasp_seed16_arm2
    path: /tmp/spas-hmm-bags/train/grasp_seed16_arm2
    scenario: grasp
    seed: 16
    arms:
      arm2: {samples: 200, contact_cycles: 40}
  - bag: grasp_seed19_arm1
    path: /tmp/spas-hmm-bags/train/grasp_seed19_arm1
    scenario: grasp
    seed: 19
    arms:
      arm1: {samples: 264, contact_cycles: 62}
  - bag: grasp_seed1_arm1
    path: /tmp/spas-hmm-bags/train/grasp_seed1_arm1
    scenario: grasp
    seed: 1
    arms:
      arm1: {samples: 253, contact_cycles: 45}
  - bag: grasp_seed22_arm2
    path: /tmp/spas-hmm-bags/train/grasp_seed22_arm2
    scenario: grasp
    seed: 22
    arms:
      arm2: {samples: 211, contact_cycles: 63}
  - bag: grasp_seed4_arm2
    path: /tmp/spas-hmm-bags/train/grasp_seed4_arm2
    scenario: grasp
    seed: 4
    arms:
      arm2: {samples: 196, contact_cycles: 49}
  - bag: grasp_seed7_arm1
    path: /tmp/spas-hmm-bags/train/grasp_seed7_arm1
    scenario: grasp
    seed: 7
    arms:
      arm1: {samples: 228, contact_cycles: 63}
  - bag: push_seed0_arm1
    path: /tmp/spas-hmm-bags/train/push_seed0_arm1
    scenario: push
    seed: 0
    arms:
      arm1: {samples: 198, contact_cycles: 46}
  - bag: push_seed12_arm1
    path: /tmp/spas-hmm-bags/train/push_seed12_arm1
    scenario: push
    seed: 12
    arms:
      arm1: {samples: 287, contact_cycles: 42}
  - bag: push_seed15_arm2
    path: /tmp/spas-hmm-bags/train/push_seed15_arm2
    scenario: push
    seed: 15
    arms:
      arm2: {samples: 225, contact_cycles: 34}
  - bag: push_seed18_arm1
    path: /tmp/spas-hmm-bags/train/push_seed18_arm1
    scenario: push
    seed: 18
    arms:
      arm1: {samples: 248, contact_cycles: 47}
  - bag: push_seed21_arm2
    path: /tmp/spas-hmm-bags/train/push_seed21_arm2
    scenario: push
    seed: 21
    arms:
      arm2: {samples: 208, contact_cycles: 53}
  - bag: push_seed3_arm2
    path: /tmp/spas-hmm-bags/train/push_seed3_arm2
    scenario: push
    seed: 3
    arms:
      arm2: {samples: 252, contact_cycles: 66}
  - bag: push_seed6_arm1
    path: /tmp/spas-hmm-bags/train/push_seed6_arm1
    scenario: push
    seed: 6
    arms:
      arm1: {samples: 204, contact_cycles: 46}
  - bag: push_seed9_arm2
    path: /tmp/spas-hmm-bags/train/push_seed9_arm2
    scenario: push
    seed: 9
    arms:
      arm2: {samples: 204, contact_cycles: 50}
  labels: {source: /sim/armN/tip_contact, k: 3}
  settings: {anchor: 3.0, smoothing: 1.0, n_iter: 100, tol: 0.001}
  features: {tip_velocity: jacobian, gripper_threshold: 0.5}
  training: {n_sequences: 24, n_frames: 5537, baum_welch_iterations: 18, converged: true, final_log_likelihood: -5532.522564504082, smoothing: 1.0, tol: 0.001}
  replay_on_training_data: {window: 10, prior: pi, touching_f1_mean: 0.9012644848632192, onset_delay_ms_median: 60.00000000000001, release_delay_ms_median: 0.0}
