- steps: 1000000
  steps_per_s: 698.8
  total_steps: 1000000
  wall_s: 1431.0
