"""Line planning: journeys and timetables, energy-versus-time curves per section, the
energy-optimal allocation of running time over a line, and re-planning from any train state."""
