"""The laboratory, on a workstation: offline runs, experiments, campaigns, metrics, figures,
reports, benchmarks and SITL launching. May import `core`, `onboard` and the simulator."""
