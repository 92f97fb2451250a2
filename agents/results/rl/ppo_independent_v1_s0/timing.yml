- steps: 3002368
  steps_per_s: 2482.3
  total_steps: 3002368
  wall_s: 1209.5
