# Local parallel runs (hydra-joblib-launcher): `hydra/launcher=local_parallel` (= joblib with 2 jobs).
defaults:
  - joblib

n_jobs: 2
