- steps: 3002368
  steps_per_s: 5065.5
  total_steps: 3002368
  wall_s: 592.7
