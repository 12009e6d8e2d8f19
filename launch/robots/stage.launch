<!-- topo_em on Stage (stage_ros) and on PR2-style bags: LaserScan base_scan in frame
     base_laser_link, base frame base_link, no sonar.
       roslaunch topo_em stage.launch use_sim_time:=true   and play the bag with its clock
     Features: launch/config/robots/stage.yaml (the shipped laser entry on base_scan, the paper's
     laser features); mapper and localizer: the shipped ones (no per-robot tuning). -->
<launch>
  <arg name="scan" default="base_scan"/>            <!-- sensor_msgs/LaserScan -->
  <!-- As pipeline.launch: -->
  <arg name="manager" default="topo_em_manager"/>
  <arg name="mapper_config" default="$(find topo_em)/launch/config/mapper.yaml"/>        <!-- the shipped tuning -->
  <arg name="localizer_config" default="$(find topo_em)/launch/config/localizer.yaml"/>
  <arg name="map_file" default=""/>                 <!-- localizer: non-empty = localisation only on this map -->
  <arg name="mapper" default="true"/>               <!-- false: no mapper (with map_file) -->
  <arg name="use_sim_time" default="false"/>        <!-- true when replaying a bag with its /clock -->

  <remap from="base_scan" to="$(arg scan)"/>
  <include file="$(find topo_em)/launch/pipeline.launch">
    <arg name="features_config" value="$(find topo_em)/launch/config/robots/stage.yaml"/>
    <arg name="manager" value="$(arg manager)"/>
    <arg name="mapper_config" value="$(arg mapper_config)"/>
    <arg name="localizer_config" value="$(arg localizer_config)"/>
    <arg name="map_file" value="$(arg map_file)"/>
    <arg name="mapper" value="$(arg mapper)"/>
    <arg name="use_sim_time" value="$(arg use_sim_time)"/>
  </include>
</launch>
