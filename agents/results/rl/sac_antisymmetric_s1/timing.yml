- steps: 1000000
  steps_per_s: 740.1
  total_steps: 1000000
  wall_s: 1351.2
