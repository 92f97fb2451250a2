- steps: 1000000
  steps_per_s: 384.5
  total_steps: 1000000
  wall_s: 2600.9
