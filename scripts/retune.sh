#!/bin/sh
# Retune every controller with rasmc-offboard tune, the same budget and the same kind of search space
# for each: its horizontal position gains and its roll/pitch attitude gains (x and y, roll and pitch
# together), each log-uniform over 1/2.5 .. 2.5 x the profile's value (LQR's weights, which go as a
# gain squared, over 1/6.25 .. 6.25 x). Writes config/f450_tuned.yaml (base f450; motor_loss_30,
# wind_gust, prototype_circle) and config/paper_tuned_search.yaml (base paper_tuned; paper_helix).
# Usage, from the repository root: sh scripts/retune.sh [SAMPLES]   (default 256; about 6 minutes on 2 cores)
set -eu
N=${1:-256}
T=".venv/bin/rasmc-offboard tune --samples $N --seed 0"

f450() {  # controller, then its four --param ranges
  c=$1; shift
  $T --controller "$c" --config f450 --scenario motor_loss_30 --scenario wind_gust --scenario prototype_circle \
     "$@" --write config/f450_tuned.yaml --json "out/tune/f450_$c.json"
}
paper() {
  c=$1; shift
  $T --controller "$c" --config paper_tuned --scenario paper_helix "$@" \
     --write config/paper_tuned_search.yaml --json "out/tune/paper_$c.json"
}
mkdir -p out/tune
rm -f config/f450_tuned.yaml config/paper_tuned_search.yaml

f450 rasmc --param 'position.c[0,1]=0.6:3.75' --param 'position.h[0,1]=1.4:8.75' \
     --param 'attitude.c[0,1]=4:25' --param 'attitude.a[0,1]=8:50'
f450 ftrasmc --param 'position.c[0,1]=1.4:8.75' --param 'position.h[0,1]=1.4:8.75' \
     --param 'attitude.c[0,1]=4:25' --param 'attitude.a[0,1]=8:50'
f450 adrc --param 'position_bandwidth_rad_s[0,1]=1:6.25' --param 'position_observer_bandwidth_rad_s[0,1]=4:25' \
     --param 'attitude_bandwidth_rad_s[0,1]=3.2:20' --param 'attitude_observer_bandwidth_rad_s[0,1]=12.8:80'
f450 lqr --param 'position_q_error[0,1]=7:275' --param 'position_q_rate[0,1]=2:80' \
     --param 'attitude_q_error[0,1]=655:25600' --param 'attitude_q_rate[0,1]=20:800'
f450 pid --param 'position.position_p[0,1]=0.38:2.4' --param 'position.velocity_p[0,1]=0.72:4.5' \
     --param 'attitude.attitude_p[0,1]=2.6:16' --param 'attitude.rate_p[0,1]=12:75'

paper rasmc --param 'position.c[0,1]=1:6.25' --param 'position.h[0,1]=1.4:8.75' \
      --param 'attitude.c[0,1]=12:75' --param 'attitude.a[0,1]=24:150'
paper ftrasmc --param 'position.c[0,1]=1.4:8.75' --param 'position.h[0,1]=1.4:8.75' \
      --param 'attitude.c[0,1]=10:62.5' --param 'attitude.a[0,1]=16:100'
paper adrc --param 'position_bandwidth_rad_s[0,1]=1.2:7.5' --param 'position_observer_bandwidth_rad_s[0,1]=4.8:30' \
      --param 'attitude_bandwidth_rad_s[0,1]=10:62.5' --param 'attitude_observer_bandwidth_rad_s[0,1]=40:250'
paper lqr --param 'position_q_error[0,1]=24:938' --param 'position_q_rate[0,1]=3.9:153' \
      --param 'attitude_q_error[0,1]=129600:5062500' --param 'attitude_q_rate[0,1]=288:11250'
paper pid --param 'position.position_p[0,1]=0.38:2.4' --param 'position.velocity_p[0,1]=0.72:4.5' \
      --param 'attitude.attitude_p[0,1]=2.6:16' --param 'attitude.rate_p[0,1]=12:75'
