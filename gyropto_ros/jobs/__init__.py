"""Batch jobs of the ``gyropto`` command. Each module has ``add_arguments(parser)`` and
``run(args) -> int``; ``gyropto_ros.cli`` lists them."""
