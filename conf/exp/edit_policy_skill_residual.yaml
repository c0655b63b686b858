# @package _global_
# Beyond the paper (closed loop on the lying bottle): edit_policy_residual on top of a Table IV skill's
# edit policy (+sweep=skills_edit_policy: results/skills/edit_policy/<skill>/seed_<k>/), e.g. env=bleach_lying.
# The skill's training steps count toward this variant's budget (pretrain_steps). Run it in the beyond sweep:
#   python run.py +exp=edit_policy_skill_residual env=bleach_lying seed=0 sweep_name=beyond budget=residual
defaults:
  - edit_policy_residual

exp_name: edit_policy_skill_residual
env:
  kwargs:
    edit_rule: ${adadex_artifacts_dir:skills}/skills/edit_policy/${env.name}/seed_${seed}/edit_rule.npz
