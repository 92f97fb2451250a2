- steps: 1000000
  steps_per_s: 407.2
  total_steps: 1000000
  wall_s: 2455.9
