"""From a recording to the readings table: sensors, the chosen pose source and the sensor mounts.

Inputs are found by message type, not by topic name: every ``sensor_msgs/Range``
topic is a sonar, every ``sensor_msgs/LaserScan`` beam a narrow reading, and
the poses come from ``nav_msgs/Odometry``, ``PoseWithCovarianceStamped`` or
``PoseStamped`` topics, or from the wheel encoders in ``/joint_states``.
"""
