- steps: 3002368
  steps_per_s: 2822.0
  total_steps: 3002368
  wall_s: 1063.9
