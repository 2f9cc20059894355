"""Environments the tasks (`lwail.tasks`) build beyond gymnasium's own: D4RL's maze2d on
gymnasium-robotics' PointMaze (`maze2d`), and Table 9's HalfCheetah with a shorter torso
(`mismatch`)."""
