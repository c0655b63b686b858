# ViViDex baseline (trajectory mapping).
kind: mapping
