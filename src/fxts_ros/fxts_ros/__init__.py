"""Shared ROS 2 plumbing of the fxts nodes: topic names, QoS, time stamps, parameters, diagnostics
and the Jazzy ``main()`` shape. No mathematics lives here."""
