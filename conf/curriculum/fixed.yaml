# sigma = 0 throughout (fixed initial object pose; Table II ablations).
mode: fixed
