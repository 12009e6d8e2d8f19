<?xml version="1.0"?>
<package format="3">
  <name>topo_em</name>
  <version>0.1.0</version>
  <description>
    Topological mapping and localisation from range sensors: a dynamic-EM Gaussian mixture
    whose states are places (Vale &amp; Ribeiro), an HMM localizer over it, nodelets for laser and
    sonar rings, rviz displays, and offline tools for rosbags and CARMEN logs.
  </description>
  <maintainer email="topo_em@example.org">topo_em developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>
  <buildtool_depend>python3-setuptools</buildtool_depend>
  <buildtool_depend>pkg-config</buildtool_depend>  <!-- CMakeLists.txt finds yaml-cpp with it -->

  <build_depend>message_generation</build_depend>
  <build_depend>qtbase5-dev</build_depend>
  <build_export_depend>message_runtime</build_export_depend>
  <exec_depend>message_runtime</exec_depend>

  <!-- core library -->
  <depend>eigen</depend>
  <!-- map files and CARMEN .gz logs -->
  <depend>yaml-cpp</depend>
  <depend>zlib</depend>

  <!-- nodelets and tools -->
  <depend>roscpp</depend>
  <depend>nodelet</depend>
  <depend>pluginlib</depend>
  <depend>std_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>diagnostic_msgs</depend>
  <depend>diagnostic_updater</depend>
  <depend>dynamic_reconfigure</depend>
  <depend>tf2</depend>
  <depend>tf2_ros</depend>
  <depend>tf2_msgs</depend>
  <depend>tf2_geometry_msgs</depend>
  <depend>message_filters</depend>
  <depend>rosbag</depend>
  <depend>rviz</depend>

  <exec_depend>rospy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- the simulator's floor-plan worlds (simulate's map option): distance transforms, Dijkstra, PNG maps -->
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-pil</exec_depend>

  <test_depend>rostest</test_depend>
  <test_depend>rosunit</test_depend>
  <test_depend>gtest</test_depend>
  <test_depend>roslaunch</test_depend>
  <!-- the headless rviz check -->
  <test_depend>xvfb</test_depend>
  <test_depend>imagemagick</test_depend>

  <export>
    <nodelet plugin="${prefix}/nodelet_plugins.xml"/>
    <rviz plugin="${prefix}/plugin_description.xml"/>
  </export>
</package>
