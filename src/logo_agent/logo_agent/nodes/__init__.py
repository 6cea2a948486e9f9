"""ROS 2 nodes: thin plumbing over the pure core."""
