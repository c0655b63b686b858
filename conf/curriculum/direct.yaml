# sigma = 1 from the start (direct training with full randomisation).
mode: direct
