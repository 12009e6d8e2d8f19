# Written by src/topo_em_sim/robots.py --write-configs from launch/config/features.yaml
# and the sources below; edit those, not this file (test_simulator compares them).
# topo_em/features: Pioneer 3-AT with RosAria and a SICK LMS200/291 (launch/robots/pioneer3at_rosaria.launch),
# front sonars 0-7, RosAria's sonar_pointcloud2 (PointCloud2).
# Sources: RosAria (amor-ros-pkg/rosaria, src/RosAria.cpp): RosAria/sonar and
#   RosAria/sonar_pointcloud2 in frame sonar_frame (no tf: the launch file publishes
#   base_link -> sonar_frame, identity), one point per transducer at its echo in the
#   robot-centre frame (ARIA local coordinates), range 0..5 m, 5 m = no echo, ~10 Hz.
#   Transducers: ARIA params/p3at.p (x, y mm; heading deg), = Stage's pioneer.inc.
#   Cone 30 deg (Polaroid/SensComp 600 series, as Stage); min_range 0.15 m (sources say
#   0.10-0.15 m; not pinned down). Laser: sicktoolbox_wrapper's sicklms, topic scan, frame
#   laser, 180 deg, 75 Hz; 8.1 m in mm mode (81.9 m in cm mode: set max_range 30 or 80).
# Mapper and localizer: the shipped mapper.yaml / localizer.yaml, untuned for this robot.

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
    topic: scan            # sicklms's scan (frame laser); relative: remap it
    timeout: 1.0           # no scan for this long: laser features missing [s]
    max_range: 8.0         # LMS200 in mm mode (8.1 m): no return counts at 8 m [m]
    place_range: 20.0      # place cap [m]: for the features every beam counts at most this far (no returns too);
                           # max_range still decides what is a return; also the feature bound. 0 = max_range
    field_of_view: 3.141592653589793  # for the feature bound [rad]
    min_valid_beams: 10
    min_valid_fraction: 0.5
    nan_is_no_return: true
  - name: sonar
    type: sonar_pointcloud2
    topic: RosAria/sonar_pointcloud2 # RosAria's private topic (relative: remap it in the launch file)
    timeout: 1.0
    # ARIA's front 8 sonars, transducer order = RosAria's point order (position [m], heading [rad]).
    transducers:
      - {frame: sonar_0, x: 0.147, y: 0.136, yaw: 1.570796, cone_angle: 0.523599, min_range: 0.150, max_range: 5.000}
      - {frame: sonar_1, x: 0.193, y: 0.119, yaw: 0.872665, cone_angle: 0.523599, min_range: 0.150, max_range: 5.000}
      - {frame: sonar_2, x: 0.227, y: 0.079, yaw: 0.523599, cone_angle: 0.523599, min_range: 0.150, max_range: 5.000}
      - {frame: sonar_3, x: 0.245, y: 0.027, yaw: 0.174533, cone_angle: 0.523599, min_range: 0.150, max_range: 5.000}
      - {frame: sonar_4, x: 0.245, y: -0.027, yaw: -0.174533, cone_angle: 0.523599, min_range: 0.150, max_range: 5.000}
      - {frame: sonar_5, x: 0.227, y: -0.079, yaw: -0.523599, cone_angle: 0.523599, min_range: 0.150, max_range: 5.000}
      - {frame: sonar_6, x: 0.193, y: -0.119, yaw: -0.872665, cone_angle: 0.523599, min_range: 0.150, max_range: 5.000}
      - {frame: sonar_7, x: 0.147, y: -0.136, yaw: -1.570796, cone_angle: 0.523599, min_range: 0.150, max_range: 5.000}
