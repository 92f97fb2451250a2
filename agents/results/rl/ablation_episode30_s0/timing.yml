- steps: 3002368
  steps_per_s: 2381.6
  total_steps: 3002368
  wall_s: 1260.7
