- steps: 1000000
  steps_per_s: 285.4
  total_steps: 1000000
  wall_s: 3504.3
