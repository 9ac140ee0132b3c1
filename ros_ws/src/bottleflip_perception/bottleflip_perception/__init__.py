"""Bottle cap perception (plain-Python algorithms) and its ROS node."""
