# Fixed pose for the first fixed_fraction of the budget (paper: 80M of 200M), then sigma += increment
# whenever the recent success rate exceeds zeta. Defaults: adadex.curriculum.CurriculumConfig.
# p_max (m) / theta_max_deg: the env's initial-pose noise range at sigma = 1 (default 0.05 m / 30 deg,
# passed to the env by adadex.run_config.env_spec; the same in every curriculum mode).
mode: curriculum
