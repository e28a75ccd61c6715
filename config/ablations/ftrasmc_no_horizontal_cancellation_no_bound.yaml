# An ablation, not a profile to fly: ftrasmc_no_horizontal_cancellation.yaml without the adaptive bound's
# switching term on x and y either (lam 0 keeps sigma_hat at 0): what is left horizontally is the paper's
# surface with c = h = 3.5, the PD that paper_tuned's LQR also is (docs/ft-rasmc.md Sec. 7).
base: ablations/ftrasmc_no_horizontal_cancellation
name: ablation_ftrasmc_no_horizontal_cancellation_no_bound
controllers:
  ftrasmc:
    position:
      lam: [0.0, 0.0, 0.3]
