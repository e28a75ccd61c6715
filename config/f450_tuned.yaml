# Tuned by rasmc-offboard tune. Objective: mean over every phase of every scenario of (RMS + 0.25 x max) position error [m], offline; infinite if a flight diverges (error > 5.0 m or non-finite).
# rasmc: rasmc-offboard tune --samples 256 --seed 0 --controller rasmc --config f450 --scenario motor_loss_30 --scenario wind_gust --scenario prototype_circle --param 'position.c[0,1]=0.6:3.75' --param 'position.h[0,1]=1.4:8.75' --param 'attitude.c[0,1]=4:25' --param 'attitude.a[0,1]=8:50' --write config/f450_tuned.yaml --json out/tune/f450_rasmc.json | scenarios motor_loss_30, wind_gust, prototype_circle; plant each scenario's own; 256 candidates, seed 0; best candidate 173, objective 0.0907 m (the base profile's gains: 0.1357 m)
# ftrasmc: rasmc-offboard tune --samples 256 --seed 0 --controller ftrasmc --config f450 --scenario motor_loss_30 --scenario wind_gust --scenario prototype_circle --param 'position.c[0,1]=1.4:8.75' --param 'position.h[0,1]=1.4:8.75' --param 'attitude.c[0,1]=4:25' --param 'attitude.a[0,1]=8:50' --write config/f450_tuned.yaml --json out/tune/f450_ftrasmc.json | scenarios motor_loss_30, wind_gust, prototype_circle; plant each scenario's own; 256 candidates, seed 0; best candidate 177, objective 0.0326 m (the base profile's gains: 0.0412 m)
# adrc: rasmc-offboard tune --samples 256 --seed 0 --controller adrc --config f450 --scenario motor_loss_30 --scenario wind_gust --scenario prototype_circle --param 'position_bandwidth_rad_s[0,1]=1:6.25' --param 'position_observer_bandwidth_rad_s[0,1]=4:25' --param 'attitude_bandwidth_rad_s[0,1]=3.2:20' --param 'attitude_observer_bandwidth_rad_s[0,1]=12.8:80' --write config/f450_tuned.yaml --json out/tune/f450_adrc.json | scenarios motor_loss_30, wind_gust, prototype_circle; plant each scenario's own; 256 candidates, seed 0; best candidate 236, objective 0.0469 m (the base profile's gains: 0.0676 m)
# lqr: rasmc-offboard tune --samples 256 --seed 0 --controller lqr --config f450 --scenario motor_loss_30 --scenario wind_gust --scenario prototype_circle --param 'position_q_error[0,1]=7:275' --param 'position_q_rate[0,1]=2:80' --param 'attitude_q_error[0,1]=655:25600' --param 'attitude_q_rate[0,1]=20:800' --write config/f450_tuned.yaml --json out/tune/f450_lqr.json | scenarios motor_loss_30, wind_gust, prototype_circle; plant each scenario's own; 256 candidates, seed 0; best candidate 236, objective 0.0614 m (the base profile's gains: 0.1022 m)
# pid: rasmc-offboard tune --samples 256 --seed 0 --controller pid --config f450 --scenario motor_loss_30 --scenario wind_gust --scenario prototype_circle --param 'position.position_p[0,1]=0.38:2.4' --param 'position.velocity_p[0,1]=0.72:4.5' --param 'attitude.attitude_p[0,1]=2.6:16' --param 'attitude.rate_p[0,1]=12:75' --write config/f450_tuned.yaml --json out/tune/f450_pid.json | scenarios motor_loss_30, wind_gust, prototype_circle; plant each scenario's own; 256 candidates, seed 0; best candidate 109, objective 0.0939 m (the base profile's gains: 0.2585 m)
base: f450
name: f450_tuned
controllers:
  rasmc:
    position:
      c: [3.6575032158472385, 3.6575032158472385, 1.5]
      h: [4.642473802767387, 4.642473802767387, 3.5]
      b: [0.5, 0.5, 0.5]
      gamma: [0.625, 3.125, 0.78]
      lam: [1.2, 1.2, 1.5]
      drag_initial: [0.0, 0.0, 0.0]
      drag_max: [1.0, 1.0, 1.0]
      sigma_initial: [0.0, 0.0, 0.0]
      sigma_max: [4.0, 4.0, 4.0]
      deadzone: 0.0
    attitude:
      c: [14.093486370952675, 14.093486370952675, 10.0]
      a: [10.573610576534703, 10.573610576534703, 20.0]
      b: [0.5, 0.5, 0.5]
      gamma: [7.2e-06, 1.4e-06, 4.7e-06]
      lam: [0.83, 0.83, 0.46]
      drag_initial: [0.0, 0.0, 0.0]
      drag_max: [0.04, 0.04, 0.05]
      sigma_initial: [0.0, 0.0, 0.0]
      sigma_max: [20.0, 20.0, 4.0]
      deadzone: 0.0
  ftrasmc:
    position:
      c: [6.562358827959875, 6.562358827959875, 3.5]
      h: [5.46845922904388, 5.46845922904388, 3.5]
      b: [0.5, 0.5, 0.5]
      observer_bandwidth_rad_s: [8.0, 8.0, 8.0]
      gamma: [0.02, 0.02, 0.02]
      drag_leak: 0.2
      drag_max_per_s: [0.5, 0.5, 0.5]
      lam: [0.3, 0.3, 0.3]
      sigma_leak: 1.0
      sigma_max: [2.0, 2.0, 2.0]
      lag_lumped_max_rad: 0.05
      lag_phase_in_s: 0.5
      surface_authority: 0.5
    attitude:
      c: [23.85704891119901, 23.85704891119901, 10.0]
      a: [27.35642571758825, 27.35642571758825, 20.0]
      b: [0.5, 0.5, 0.5]
      observer_bandwidth_rad_s: [8.0, 8.0, 8.0]
      gamma: [0.02, 0.02, 0.02]
      drag_leak: 0.2
      drag_max_per_s: [2.0, 2.0, 2.0]
      lam: [0.3, 0.3, 0.3]
      sigma_leak: 1.0
      sigma_max: [4.0, 4.0, 4.0]
      fault_time_constant_s: 0.1
      surface_authority: 0.5
  adrc:
    position_bandwidth_rad_s: [6.041249320977607, 6.041249320977607, 2.5]
    position_observer_bandwidth_rad_s: [7.24174391300113, 7.24174391300113, 10.0]
    attitude_bandwidth_rad_s: [17.62188353571308, 17.62188353571308, 8.0]
    attitude_observer_bandwidth_rad_s: [30.104955137680967, 30.104955137680967, 32.0]
  lqr:
    position_q_integral: [15.2587890625, 15.2587890625, 15.2587890625]
    position_q_error: [256.9095838794986, 256.9095838794986, 43.9453125]
    position_q_rate: [6.605907136985854, 6.605907136985854, 12.890625]
    position_r: 1.0
    position_integral_max_mps2: 3.0
    attitude_q_error: [19873.215555789542, 19873.215555789542, 4096.0]
    attitude_q_rate: [111.86465715166727, 111.86465715166727, 128.0]
    attitude_r: 1.0
  pid:
    position:
      position_p: [2.206156278632944, 2.206156278632944, 1.0]
      velocity_p: [4.447078462504536, 4.447078462504536, 4.0]
      velocity_i: [0.4, 0.4, 2.0]
      velocity_d: [0.2, 0.2, 0.0]
      velocity_d_cutoff_hz: 5.0
      velocity_max_xy_mps: 12.0
      velocity_max_up_mps: 3.0
      velocity_max_down_mps: 1.5
    attitude:
      attitude_p: [8.491376584220511, 8.491376584220511, 2.8]
      rate_max_rad_s: [3.84, 3.84, 3.49]
      rate_p: [14.43810130171417, 14.43810130171417, 4.0]
      rate_i: [40.0, 40.0, 2.0]
      rate_d: [0.6, 0.6, 0.0]
      rate_i_max_rad_s2: [60.0, 60.0, 6.0]
      rate_d_cutoff_hz: 30.0
