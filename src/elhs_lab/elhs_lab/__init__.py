"""ROS-free lab tooling of the elhs bench suite.

The paper's experiments, tuning and comparison, figures, the offline CLI
(``python -m elhs_lab.cli``), the core benchmark, and bag reading, recovery and
summaries from the definitions embedded in each bag. Nothing here imports rclpy.
"""
