"""topo_em's 2D range simulator: polygon worlds, a SICK-like laser, a sonar ring, drifting
odometry and moving people, written to rosbags with ground-truth place labels.

world.py      geometry, exact vectorised ray casting, place regions
worlds.py     the paper's corridor/entrance/room and an office floor
motion.py     route following, odometry drift, people
sensors.py    laser and sonar models
simulation.py a run as arrays (no ROS)
bag_writer.py the rosbag (needs the workspace sourced for topo_em/PlaceLabel)
analysis.py   per-place free-area statistics read back from a bag
"""
