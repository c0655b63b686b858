# @package _global_
# AdaDexGrasp (ours): trajectory-following reward + sigma/zeta curriculum, tested at sigma = 1.

exp_name: ours
