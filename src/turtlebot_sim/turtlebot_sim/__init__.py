"""TurtleBot3 Burger simulators: the paper's kinematic model and a PyBullet physics world."""
