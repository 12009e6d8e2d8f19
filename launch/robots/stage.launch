<!-- topo_em on Stage (stage_ros) and on PR2-style bags: LaserScan base_scan in frame
     base_laser_link, base frame base_link, no sonar.
       roslaunch topo_em stage.launch use_sim_time:=true   and play the bag with its clock
     Features: launch/config/robots/stage.yaml (the shipped laser entry and laser features, on
     base_scan); mapper and localizer: the shipped ones (no per-robot tuning). -->
<launch>
  <arg name="scan" default="base_scan" doc="sensor_msgs/LaserScan topic"/>
  <arg name="features_config" default="$(find topo_em)/launch/config/robots/stage.yaml" doc="the features nodelet's parameter file; default: this preset's (copy it to change publish_on or publish_rate)"/>
  <!-- As pipeline.launch: -->
  <arg name="manager" default="topo_em_manager" doc="the nodelet manager's name; the three nodelets load into it"/>
  <arg name="mapper_config" default="$(find topo_em)/launch/config/mapper.yaml" doc="the mapper nodelet's parameter file (the shipped one: no per-robot tuning)"/>
  <arg name="localizer_config" default="$(find topo_em)/launch/config/localizer.yaml" doc="the localizer nodelet's parameter file"/>
  <arg name="map_file" default="" doc="optional (default empty: the localizer follows the mapper); a saved map file: the localizer localises on it only"/>
  <arg name="mapper" default="true" doc="false: no mapper (with map_file)"/>
  <arg name="use_sim_time" default="false" doc="true when replaying a bag with its /clock"/>

  <remap from="base_scan" to="$(arg scan)"/>
  <include file="$(find topo_em)/launch/pipeline.launch">
    <arg name="features_config" value="$(arg features_config)"/>
    <arg name="manager" value="$(arg manager)"/>
    <arg name="mapper_config" value="$(arg mapper_config)"/>
    <arg name="localizer_config" value="$(arg localizer_config)"/>
    <arg name="map_file" value="$(arg map_file)"/>
    <arg name="mapper" value="$(arg mapper)"/>
    <arg name="use_sim_time" value="$(arg use_sim_time)"/>
  </include>
</launch>
