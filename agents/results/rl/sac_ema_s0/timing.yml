- steps: 1000000
  steps_per_s: 382.0
  total_steps: 1000000
  wall_s: 2617.6
