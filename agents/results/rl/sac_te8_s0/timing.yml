- steps: 1000000
  steps_per_s: 700.3
  total_steps: 1000000
  wall_s: 1427.9
