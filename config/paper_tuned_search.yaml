# Tuned by rasmc-offboard tune. Objective: mean over every phase of every scenario of (RMS + 0.25 x max) position error [m], offline; infinite if a flight diverges (error > 5.0 m or non-finite).
# rasmc: rasmc-offboard tune --samples 256 --seed 0 --controller rasmc --config paper_tuned --scenario paper_helix --param 'position.c[0,1]=1:6.25' --param 'position.h[0,1]=1.4:8.75' --param 'attitude.c[0,1]=12:75' --param 'attitude.a[0,1]=24:150' --write config/paper_tuned_search.yaml --json out/tune/paper_rasmc.json | scenarios paper_helix; plant each scenario's own; 256 candidates, seed 0; best candidate 214, objective 0.0349 m (the base profile's gains: 0.0526 m)
# ftrasmc: rasmc-offboard tune --samples 256 --seed 0 --controller ftrasmc --config paper_tuned --scenario paper_helix --param 'position.c[0,1]=1.4:8.75' --param 'position.h[0,1]=1.4:8.75' --param 'attitude.c[0,1]=10:62.5' --param 'attitude.a[0,1]=16:100' --write config/paper_tuned_search.yaml --json out/tune/paper_ftrasmc.json | scenarios paper_helix; plant each scenario's own; 256 candidates, seed 0; best candidate 236, objective 0.0145 m (the base profile's gains: 0.0208 m)
# adrc: rasmc-offboard tune --samples 256 --seed 0 --controller adrc --config paper_tuned --scenario paper_helix --param 'position_bandwidth_rad_s[0,1]=1.2:7.5' --param 'position_observer_bandwidth_rad_s[0,1]=4.8:30' --param 'attitude_bandwidth_rad_s[0,1]=10:62.5' --param 'attitude_observer_bandwidth_rad_s[0,1]=40:250' --write config/paper_tuned_search.yaml --json out/tune/paper_adrc.json | scenarios paper_helix; plant each scenario's own; 256 candidates, seed 0; best candidate 10, objective 0.0395 m (the base profile's gains: 0.0534 m)
# lqr: rasmc-offboard tune --samples 256 --seed 0 --controller lqr --config paper_tuned --scenario paper_helix --param 'position_q_error[0,1]=24:938' --param 'position_q_rate[0,1]=3.9:153' --param 'attitude_q_error[0,1]=129600:5062500' --param 'attitude_q_rate[0,1]=288:11250' --write config/paper_tuned_search.yaml --json out/tune/paper_lqr.json | scenarios paper_helix; plant each scenario's own; 256 candidates, seed 0; best candidate 58, objective 0.0251 m (the base profile's gains: 0.0275 m)
# pid: rasmc-offboard tune --samples 256 --seed 0 --controller pid --config paper_tuned --scenario paper_helix --param 'position.position_p[0,1]=0.38:2.4' --param 'position.velocity_p[0,1]=0.72:4.5' --param 'attitude.attitude_p[0,1]=2.6:16' --param 'attitude.rate_p[0,1]=12:75' --write config/paper_tuned_search.yaml --json out/tune/paper_pid.json | scenarios paper_helix; plant each scenario's own; 256 candidates, seed 0; best candidate 134, objective 0.0858 m (the base profile's gains: 0.3738 m)
base: paper_tuned
name: paper_tuned_search
controllers:
  rasmc:
    position:
      c: [6.01831526814869, 6.01831526814869, 2.5]
      h: [1.9239083192695479, 1.9239083192695479, 3.5]
      b: [0.5, 0.5, 0.5]
      gamma: [0.4, 2.0, 0.5]
      lam: [1.2, 1.2, 1.5]
      drag_initial: [0.0, 0.0, 0.0]
      drag_max: [1.0, 1.0, 1.0]
      sigma_initial: [0.0, 0.0, 0.0]
      sigma_max: [4.0, 4.0, 4.0]
      deadzone: 0.0
    attitude:
      c: [55.912274396090474, 55.912274396090474, 30.0]
      a: [33.86800986659457, 33.86800986659457, 60.0]
      b: [0.5, 0.5, 0.5]
      gamma: [0.05, 0.01, 0.01]
      lam: [0.01, 0.01, 0.01]
      drag_initial: [0.0, 0.0, 0.0]
      drag_max: [1.0, 1.0, 1.0]
      sigma_initial: [0.0, 0.0, 0.0]
      sigma_max: [4.0, 4.0, 4.0]
      deadzone: 0.0
  ftrasmc:
    position:
      c: [8.457749049368648, 8.457749049368648, 3.5]
      h: [2.534610369550396, 2.534610369550396, 3.5]
      b: [0.5, 0.5, 0.5]
      observer_bandwidth_rad_s: [40.0, 40.0, 40.0]
      observer_noise_budget_mps2: 0.03
      gamma: [0.02, 0.02, 0.02]
      drag_leak: 0.2
      drag_max_per_s: [0.1, 0.1, 0.1]
      lam: [0.3, 0.3, 0.3]
      sigma_leak: 1.0
      sigma_max: [2.0, 2.0, 2.0]
      lag_lumped_max_rad: 0.05
      lag_phase_in_s: 0.5
      surface_authority: 0.5
    attitude:
      c: [55.0683860491034, 55.0683860491034, 25.0]
      a: [37.631193922101225, 37.631193922101225, 40.0]
      b: [0.5, 0.5, 0.5]
      observer_bandwidth_rad_s: [50.0, 50.0, 50.0]
      gamma: [0.02, 0.02, 0.02]
      drag_leak: 0.2
      drag_max_per_s: [0.1, 0.1, 0.1]
      lam: [0.3, 0.3, 0.3]
      sigma_leak: 1.0
      sigma_max: [4.0, 4.0, 4.0]
      fault_time_constant_s: 0.1
      surface_authority: 0.5
  adrc:
    position_bandwidth_rad_s: [2.992212652545778, 2.992212652545778, 3.0]
    position_observer_bandwidth_rad_s: [6.992985079853918, 6.992985079853918, 12.0]
    attitude_bandwidth_rad_s: [30.988970756384926, 30.988970756384926, 25.0]
    attitude_observer_bandwidth_rad_s: [72.22403544425076, 72.22403544425076, 100.0]
  lqr:
    position_q_integral: [0.0, 0.0, 0.0]
    position_q_error: [176.98984036772353, 176.98984036772353, 150.0625]
    position_q_rate: [35.984092565225154, 35.984092565225154, 24.5]
    position_r: 1.0
    position_integral_max_mps2: 3.0
    attitude_q_error: [252982.58135820655, 252982.58135820655, 810000.0]
    attitude_q_rate: [8807.863357935265, 8807.863357935265, 1800.0]
    attitude_r: 1.0
  pid:
    position:
      position_p: [1.4530544386364717, 1.4530544386364717, 1.0]
      velocity_p: [4.408991753133355, 4.408991753133355, 4.0]
      velocity_i: [0.4, 0.4, 2.0]
      velocity_d: [0.2, 0.2, 0.0]
      velocity_d_cutoff_hz: 5.0
      velocity_max_xy_mps: 12.0
      velocity_max_up_mps: 3.0
      velocity_max_down_mps: 1.5
    attitude:
      attitude_p: [12.361761065373218, 12.361761065373218, 2.8]
      rate_max_rad_s: [3.84, 3.84, 3.49]
      rate_p: [37.8919044253644, 37.8919044253644, 4.0]
      rate_i: [40.0, 40.0, 2.0]
      rate_d: [0.6, 0.6, 0.0]
      rate_i_max_rad_s2: [60.0, 60.0, 6.0]
      rate_d_cutoff_hz: 30.0
