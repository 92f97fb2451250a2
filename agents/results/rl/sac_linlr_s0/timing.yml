- steps: 1000000
  steps_per_s: 440.1
  total_steps: 1000000
  wall_s: 2272.0
