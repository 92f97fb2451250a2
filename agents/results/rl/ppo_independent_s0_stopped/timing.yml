- steps: 255808
  steps_per_s: 1755.8
  total_steps: 255808
  wall_s: 145.7
