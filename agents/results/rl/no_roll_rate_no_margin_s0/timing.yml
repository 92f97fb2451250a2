- steps: 3002368
  steps_per_s: 2337.8
  total_steps: 3002368
  wall_s: 1284.3
