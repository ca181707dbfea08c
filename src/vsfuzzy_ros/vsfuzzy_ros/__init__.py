"""
The thin ROS layer shared by the vsfuzzy nodes (rclpy).

Parameter declaration on a node, QoS profiles, JointState conversion, the node main loop, and
starting the nodes as processes.  The parameter specifications themselves are pure:
``vsfuzzy_params``.
"""
