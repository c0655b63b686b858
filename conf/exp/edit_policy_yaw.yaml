# @package _global_
# Beyond the paper: the edit policy with a sixth action, grasp_yaw: the whole hand trajectory turned
# about the object's vertical axis (+-30 deg), so the grasp can be taken from another side of the object than
# the object-centric move gives (on mustard_pose1 at sigma = 1, not turning the grasp with the object's yaw
# lifted 22 of 30 poses where turning it fully lifted 18; adadex.retarget.edit.ReferenceEdit.grasp_yaw).
defaults:
  - edit_policy

exp_name: edit_policy_yaw
edit_policy:
  grasp_yaw_range: 0.5236  # rad (30 deg, the paper's yaw range): project choice
