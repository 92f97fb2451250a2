- steps: 1000000
  steps_per_s: 489.6
  total_steps: 1000000
  wall_s: 2042.5
