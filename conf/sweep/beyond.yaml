# @package _global_
# Beyond the paper (README "Beyond the paper"): the edit search, fixed pose and object-centric at
# sigma = 1, on one bottle and one box, 3 seeds (12 runs, ~1 h on one CPU core).
#   python run.py -m +sweep=beyond budget=search
# The committed results/beyond/ ran the demo_edit_oc rows with budget=search and the demo_edit rows with
# budget=search_short (python run.py -m +exp=demo_edit env=mustard_pose1,sugar_pose1 seed=0,1,2
# budget=search_short sweep_name=beyond).
sweep_name: beyond
hydra:
  sweeper:
    params:
      +exp: demo_edit_oc,demo_edit
      env: mustard_pose1,sugar_pose1
      seed: range(3)
