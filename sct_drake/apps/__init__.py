"""The commands' own modules: the closed-loop simulation, the demo, teleoperation, and the options
and output helpers the command line shares."""
