"""
The thin ROS layer shared by the vsfuzzy nodes.

``vsfuzzy_ros.params`` is pure Python (the cores use it to validate settings); the other modules
import rclpy.
"""
