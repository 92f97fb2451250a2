- steps: 3002368
  steps_per_s: 4306.5
  total_steps: 3002368
  wall_s: 697.2
