"""Workspace-wide pytest setup: ROS 2 discovery stays on loopback, one random domain per run.

This runs before any test module imports rclpy, and every subprocess a test starts
inherits the environment, so no test can reach beyond 127.0.0.1.
"""
import os
import random

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_STATIC_PEERS', None)
os.environ['ROS_DOMAIN_ID'] = str(random.SystemRandom().randint(1, 100))
os.environ.setdefault('OMP_NUM_THREADS', '1')
