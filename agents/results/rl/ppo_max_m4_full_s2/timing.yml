- steps: 3002368
  steps_per_s: 2578.3
  total_steps: 3002368
  wall_s: 1164.5
