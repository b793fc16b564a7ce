"""gyropto_ros: digital twin and semi-active controller of the GyroPTO wave-energy point absorber.

Pure core (no rclpy): ``model``, ``waves``, ``control``, ``metrics``, ``config``.
ROS shells: ``sim_node``, ``controller_node``, ``wave_node`` and the glue in ``io``.
"""

__version__ = "0.1.0"
