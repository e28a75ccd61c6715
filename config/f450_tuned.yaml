# Tuned by rasmc-offboard tune. Objective: mean over every phase of every scenario of (RMS + 0.25 x max) position error [m], offline; infinite if a flight diverges (error > 5.0 m or non-finite).
# rasmc: rasmc-offboard tune --samples 48 --seed 0 --controller rasmc --config f450 --scenario motor_loss_30 --scenario wind_gust --scenario prototype_circle --param 'position.c[0,1]=0.6:3.75' --param 'position.h[0,1]=1.4:8.75' --param 'attitude.c[0,1]=4:25' --param 'attitude.a[0,1]=8:50' --write config/f450_tuned.yaml --json out/tune/f450_rasmc.json | scenarios motor_loss_30, wind_gust, prototype_circle; plant each scenario's own; 48 candidates, seed 0; best candidate 46, objective 0.0921 m (the base profile's gains: 0.1357 m)
# ftrasmc: rasmc-offboard tune --samples 48 --seed 0 --controller ftrasmc --config f450 --scenario motor_loss_30 --scenario wind_gust --scenario prototype_circle --param 'position.c[0,1]=1.4:8.75' --param 'position.h[0,1]=1.4:8.75' --param 'attitude.c[0,1]=4:25' --param 'attitude.a[0,1]=8:50' --write config/f450_tuned.yaml --json out/tune/f450_ftrasmc.json | scenarios motor_loss_30, wind_gust, prototype_circle; plant each scenario's own; 48 candidates, seed 0; best candidate 16, objective 0.0339 m (the base profile's gains: 0.0407 m)
# adrc: rasmc-offboard tune --samples 48 --seed 0 --controller adrc --config f450 --scenario motor_loss_30 --scenario wind_gust --scenario prototype_circle --param 'position_bandwidth_rad_s[0,1]=1:6.25' --param 'position_observer_bandwidth_rad_s[0,1]=4:25' --param 'attitude_bandwidth_rad_s[0,1]=3.2:20' --param 'attitude_observer_bandwidth_rad_s[0,1]=12.8:80' --write config/f450_tuned.yaml --json out/tune/f450_adrc.json | scenarios motor_loss_30, wind_gust, prototype_circle; plant each scenario's own; 48 candidates, seed 0; best candidate 16, objective 0.0541 m (the base profile's gains: 0.0676 m)
# lqr: rasmc-offboard tune --samples 48 --seed 0 --controller lqr --config f450 --scenario motor_loss_30 --scenario wind_gust --scenario prototype_circle --param 'position_q_error[0,1]=7:275' --param 'position_q_rate[0,1]=2:80' --param 'attitude_q_error[0,1]=655:25600' --param 'attitude_q_rate[0,1]=20:800' --write config/f450_tuned.yaml --json out/tune/f450_lqr.json | scenarios motor_loss_30, wind_gust, prototype_circle; plant each scenario's own; 48 candidates, seed 0; best candidate 42, objective 0.0641 m (the base profile's gains: 0.1022 m)
base: f450
name: f450_tuned
controllers:
  rasmc:
    position:
      c: [3.314891518504935, 3.314891518504935, 1.5]
      h: [3.6798051008114014, 3.6798051008114014, 3.5]
      b: [0.5, 0.5, 0.5]
      gamma: [0.625, 3.125, 0.78]
      lam: [1.2, 1.2, 1.5]
      drag_initial: [0.0, 0.0, 0.0]
      drag_max: [1.0, 1.0, 1.0]
      sigma_initial: [0.0, 0.0, 0.0]
      sigma_max: [4.0, 4.0, 4.0]
      deadzone: 0.0
    attitude:
      c: [14.846397212551805, 14.846397212551805, 10.0]
      a: [13.08736076709301, 13.08736076709301, 20.0]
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
      c: [5.836493481964152, 5.836493481964152, 3.5]
      h: [3.992594733481842, 3.992594733481842, 3.5]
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
      c: [14.973075427463252, 14.973075427463252, 10.0]
      a: [44.12532439112602, 44.12532439112602, 20.0]
      b: [0.5, 0.5, 0.5]
      observer_bandwidth_rad_s: [20.0, 20.0, 20.0]
      gamma: [0.02, 0.02, 0.02]
      drag_leak: 0.2
      drag_max_per_s: [2.0, 2.0, 2.0]
      lam: [0.3, 0.3, 0.3]
      sigma_leak: 1.0
      sigma_max: [4.0, 4.0, 4.0]
      fault_time_constant_s: 0.1
      surface_authority: 0.5
  adrc:
    position_bandwidth_rad_s: [4.16892391568868, 4.16892391568868, 2.5]
    position_observer_bandwidth_rad_s: [11.407413524233833, 11.407413524233833, 10.0]
    attitude_bandwidth_rad_s: [11.978460341970603, 11.978460341970603, 8.0]
    attitude_observer_bandwidth_rad_s: [70.60051902580162, 70.60051902580162, 32.0]
  lqr:
    position_q_integral: [15.2587890625, 15.2587890625, 15.2587890625]
    position_q_error: [210.04342525339828, 210.04342525339828, 43.9453125]
    position_q_rate: [2.5859092973737887, 2.5859092973737887, 12.890625]
    position_r: 1.0
    position_integral_max_mps2: 3.0
    attitude_q_error: [16372.935770106855, 16372.935770106855, 4096.0]
    attitude_q_rate: [624.2026861055454, 624.2026861055454, 128.0]
    attitude_r: 1.0
