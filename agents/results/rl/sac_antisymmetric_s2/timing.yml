- steps: 1000000
  steps_per_s: 733.1
  total_steps: 1000000
  wall_s: 1364.1
