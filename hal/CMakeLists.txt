# Hardware abstraction: simulated and real stereo cameras and head motor boards.
