- steps: 1000000
  steps_per_s: 360.1
  total_steps: 1000000
  wall_s: 2776.8
