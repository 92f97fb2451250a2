- steps: 3002368
  steps_per_s: 3004.3
  total_steps: 3002368
  wall_s: 999.3
