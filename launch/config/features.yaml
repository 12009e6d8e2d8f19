# topo_em/features nodelet: private parameters. The sensors below describe the demo robot
# (the simulator's SICK-like laser and 16-sonar ring); describe your robot's the same way.
# Unset keys keep their built-in defaults, which are this file's values (param_tables.h;
# test_shipped_defaults fails when they drift apart) but the sensors, which must be listed: an
# unset laser max_range is 80 m (SICK LMS 2xx), an unset place_range 20 m.
# The features (issue 15: the set that did best on the buildings benchmark, 19 simulated floor
# plans, and the CARMEN logs; README, Results): the laser's range standard deviation, the share
# of its beams at the place cap and the distance of its free polygon's centroid, under a 20 m
# place cap (the laser entry's place_range below). Each separates corridors from rooms in the
# same direction in every building measured (ROC AUC 0.50-0.99, mean 0.70-0.83), where the free
# area and the sonar's flip between buildings. The paper's 4-vector (laser and sonar free-area
# mean and variance) is the paper preset, launch/config/paper/features.yaml.

features: [laser_range_std, laser_capped_ratio, laser_centroid_distance]
               # other keys per sensor: area_mean, area_variance, range_mean, range_std, max_range_ratio,
               # compactness, as <sensor name>_<key>; lasers only: discontinuity_ratio [1],
               # perimeter [m], elongation [1] (1 - sqrt(lambda_min/lambda_max) of the free
               # polygon's moments: 0 disc, 1 - b/a an a x b rectangle), centroid_distance [m]
               # (polygon centroid to sensor), jump_mean, jump_std [m] (|r_i - r_i+1| between
               # neighbouring beams), capped_ratio [1] (beams at the place cap); units, bounds:
               # README, features nodelet. A laser entry's place_range caps them all.
window: 2.0    # statistics window [s]
min_count: 3   # usable readings a window needs before its features are present
time_reset_threshold: 0.5  # time going back by more than this resets every window (rosbag loop) [s]
base_frame: base_link      # frame of the sonar geometry; sonar clouds are transformed into it (tf)
publish_on: laser          # one Observation per message of this sensor ...
publish_rate: 0.0          # ... or, when > 0, at this rate [Hz] (ROS time: works with use_sim_time)
# With publish_on: skip its messages less than 0.9 x this after the last published one [s]; 0 =
# every message. 0.1 (the code's default too): the mapper's parameters (a 20,000-observation
# store = 33 min, a re-fit per 50 = 5 s) assume ~10 Hz
# observations, whatever the laser's rate (a 40 Hz one publishes on every 4th scan; every scan
# still feeds the windows). A 10 Hz laser's jittered stamps all pass.
min_publish_interval: 0.1
# Readings go to the windows in stamp order, not arrival order (a sonar message stamped just
# before a scan may arrive just after it): each waits until every other sensor has delivered a
# newer one, or until a reading stamped sync_slop later has come (stamp time: bag time under
# rosbag play, whatever its rate) and it has waited sync_slop of wall time too, or
# sync_timeout of wall time (every sensor stopped). A scan's Observation holds every reading
# stamped up to the scan's stamp. Data more than sync_slop behind the newest is late: counted
# on /diagnostics, used for later observations only. 0.05: two periods of a 40 Hz laser, half
# of a 10 Hz one; 0 = arrival order.
sync_slop: 0.05            # [s]
sync_timeout: 0.5          # [s, wall]

sensors:
  - name: laser            # feature prefix
    type: laser            # sensor_msgs/LaserScan
    topic: scan            # relative: remap it in the launch file
    timeout: 1.0           # no scan for this long: laser features missing [s]
    max_range: 30.0        # beams without return count at this range; also the feature bound [m] (SICK LMS: 8, 30 or 80)
    place_range: 20.0      # place cap [m]: for the features every beam counts at most this far (no returns too);
                           # max_range still decides what is a return; also the feature bound. 0 = max_range
    field_of_view: 3.141592653589793  # for the feature bound [rad]
    min_valid_beams: 10
    min_valid_fraction: 0.5
    nan_is_no_return: true
  - name: sonar
    type: sonar_pointcloud # sonar_range (sensor_msgs/Range, one per transducer, by frame_id) |
                           # sonar_pointcloud (sensor_msgs/PointCloud) | sonar_pointcloud2
    topic: sonar
    timeout: 1.0
    # The ring in base_frame: position [m], heading [rad], full cone angle [rad], echo limits [m].
    # Either inline (this is the simulator's 16-sonar ring) or, with transducers_param: NAME,
    # read from the private parameter NAME (e.g. the sonar_transducers list the simulator's
    # --sonar-yaml writes, loaded with rosparam).
    transducers:
      - {frame: sonar_0, x: 0.250000, y: 0.000000, yaw: 0.000000, cone_angle: 0.436332, min_range: 0.150, max_range: 5.000}
      - {frame: sonar_1, x: 0.230970, y: 0.095671, yaw: 0.392699, cone_angle: 0.436332, min_range: 0.150, max_range: 5.000}
      - {frame: sonar_2, x: 0.176777, y: 0.176777, yaw: 0.785398, cone_angle: 0.436332, min_range: 0.150, max_range: 5.000}
      - {frame: sonar_3, x: 0.095671, y: 0.230970, yaw: 1.178097, cone_angle: 0.436332, min_range: 0.150, max_range: 5.000}
      - {frame: sonar_4, x: 0.000000, y: 0.250000, yaw: 1.570796, cone_angle: 0.436332, min_range: 0.150, max_range: 5.000}
      - {frame: sonar_5, x: -0.095671, y: 0.230970, yaw: 1.963495, cone_angle: 0.436332, min_range: 0.150, max_range: 5.000}
      - {frame: sonar_6, x: -0.176777, y: 0.176777, yaw: 2.356194, cone_angle: 0.436332, min_range: 0.150, max_range: 5.000}
      - {frame: sonar_7, x: -0.230970, y: 0.095671, yaw: 2.748894, cone_angle: 0.436332, min_range: 0.150, max_range: 5.000}
      - {frame: sonar_8, x: -0.250000, y: 0.000000, yaw: 3.141593, cone_angle: 0.436332, min_range: 0.150, max_range: 5.000}
      - {frame: sonar_9, x: -0.230970, y: -0.095671, yaw: -2.748894, cone_angle: 0.436332, min_range: 0.150, max_range: 5.000}
      - {frame: sonar_10, x: -0.176777, y: -0.176777, yaw: -2.356194, cone_angle: 0.436332, min_range: 0.150, max_range: 5.000}
      - {frame: sonar_11, x: -0.095671, y: -0.230970, yaw: -1.963495, cone_angle: 0.436332, min_range: 0.150, max_range: 5.000}
      - {frame: sonar_12, x: -0.000000, y: -0.250000, yaw: -1.570796, cone_angle: 0.436332, min_range: 0.150, max_range: 5.000}
      - {frame: sonar_13, x: 0.095671, y: -0.230970, yaw: -1.178097, cone_angle: 0.436332, min_range: 0.150, max_range: 5.000}
      - {frame: sonar_14, x: 0.176777, y: -0.176777, yaw: -0.785398, cone_angle: 0.436332, min_range: 0.150, max_range: 5.000}
      - {frame: sonar_15, x: 0.230970, y: -0.095671, yaw: -0.392699, cone_angle: 0.436332, min_range: 0.150, max_range: 5.000}
