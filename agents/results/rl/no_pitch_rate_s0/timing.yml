- steps: 3002368
  steps_per_s: 4144.2
  total_steps: 3002368
  wall_s: 724.5
