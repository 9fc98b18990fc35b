"""A configuration: the settings' schema and files, the robot's parameters, the gains, the scenario, the keys.

:class:`~spacemanip.config.robot.Robot` is the model (:mod:`spacemanip.model`) with one set of parameters.
"""
