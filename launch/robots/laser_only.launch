<!-- topo_em on a robot with one 2D laser and no sonar (TurtleBot-, Husky-class):
       roslaunch topo_em laser_only.launch scan:=/your/scan
     Features: launch/config/robots/laser_only.yaml (the shipped features.yaml with its laser
     only: its laser features laser_range_std, laser_capped_ratio, laser_centroid_distance under
     the 20 m place cap); mapper and localizer:
     the shipped mapper.yaml / localizer.yaml (no per-robot tuning). -->
<launch>
  <arg name="scan" default="scan" doc="sensor_msgs/LaserScan topic"/>
  <arg name="features_config" default="$(find topo_em)/launch/config/robots/laser_only.yaml" doc="the features nodelet's parameter file; default: this preset's (copy it to change publish_on or publish_rate)"/>
  <!-- As pipeline.launch: -->
  <arg name="manager" default="topo_em_manager" doc="the nodelet manager's name; the three nodelets load into it"/>
  <arg name="mapper_config" default="$(find topo_em)/launch/config/mapper.yaml" doc="the mapper nodelet's parameter file (the shipped one: no per-robot tuning)"/>
  <arg name="localizer_config" default="$(find topo_em)/launch/config/localizer.yaml" doc="the localizer nodelet's parameter file"/>
  <arg name="map_file" default="" doc="optional (default empty: the localizer follows the mapper); a saved map file: the localizer localises on it only"/>
  <arg name="mapper" default="true" doc="false: no mapper (with map_file)"/>
  <arg name="use_sim_time" default="false" doc="true when replaying a bag with its /clock"/>

  <include file="$(find topo_em)/launch/pipeline.launch">
    <arg name="features_config" value="$(arg features_config)"/>
    <arg name="scan" value="$(arg scan)"/>
    <arg name="manager" value="$(arg manager)"/>
    <arg name="mapper_config" value="$(arg mapper_config)"/>
    <arg name="localizer_config" value="$(arg localizer_config)"/>
    <arg name="map_file" value="$(arg map_file)"/>
    <arg name="mapper" value="$(arg mapper)"/>
    <arg name="use_sim_time" value="$(arg use_sim_time)"/>
  </include>
</launch>
