- steps: 3002368
  steps_per_s: 3513.4
  total_steps: 3002368
  wall_s: 854.6
