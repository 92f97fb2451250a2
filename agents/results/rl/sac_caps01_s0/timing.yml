- steps: 1000000
  steps_per_s: 403.4
  total_steps: 1000000
  wall_s: 2478.9
