"""Demonstrations as rosbag2 files: record, read into datasets, replay, inspect."""
