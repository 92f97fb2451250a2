- steps: 3002368
  steps_per_s: 2467.8
  total_steps: 3002368
  wall_s: 1216.6
