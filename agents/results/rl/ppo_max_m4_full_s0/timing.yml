- steps: 3002368
  steps_per_s: 2469.6
  total_steps: 3002368
  wall_s: 1215.7
