- steps: 3002368
  steps_per_s: 3002.1
  total_steps: 3002368
  wall_s: 1000.1
