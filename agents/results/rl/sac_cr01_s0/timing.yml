- steps: 1000000
  steps_per_s: 748.1
  total_steps: 1000000
  wall_s: 1336.8
