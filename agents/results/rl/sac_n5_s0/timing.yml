- steps: 1000000
  steps_per_s: 683.9
  total_steps: 1000000
  wall_s: 1462.3
