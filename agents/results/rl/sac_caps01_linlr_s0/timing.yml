- steps: 1000000
  steps_per_s: 319.0
  total_steps: 1000000
  wall_s: 3134.3
