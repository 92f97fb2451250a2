- steps: 3002368
  steps_per_s: 4428.5
  total_steps: 3002368
  wall_s: 678.0
