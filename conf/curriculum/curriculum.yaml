# Fixed pose for the first fixed_fraction of the budget (paper: 80M of 200M), then sigma += increment
# whenever the recent success rate exceeds zeta. Defaults: adadex.curriculum.CurriculumConfig.
mode: curriculum
