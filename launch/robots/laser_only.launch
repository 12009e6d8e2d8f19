<!-- topo_em on a robot with one 2D laser and no sonar (TurtleBot-, Husky-class):
       roslaunch topo_em laser_only.launch scan:=/your/scan
     Features: launch/config/robots/laser_only.yaml (the shipped features.yaml with its laser
     only: the paper's laser features laser_area_mean, laser_area_variance); mapper and localizer:
     the shipped mapper.yaml / localizer.yaml (no per-robot tuning). -->
<launch>
  <arg name="scan" default="scan"/>                 <!-- sensor_msgs/LaserScan -->
  <!-- As pipeline.launch: -->
  <arg name="manager" default="topo_em_manager"/>
  <arg name="mapper_config" default="$(find topo_em)/launch/config/mapper.yaml"/>        <!-- the shipped tuning -->
  <arg name="localizer_config" default="$(find topo_em)/launch/config/localizer.yaml"/>
  <arg name="map_file" default=""/>                 <!-- localizer: non-empty = localisation only on this map -->
  <arg name="mapper" default="true"/>               <!-- false: no mapper (with map_file) -->
  <arg name="use_sim_time" default="false"/>        <!-- true when replaying a bag with its /clock -->

  <include file="$(find topo_em)/launch/pipeline.launch">
    <arg name="features_config" value="$(find topo_em)/launch/config/robots/laser_only.yaml"/>
    <arg name="scan" value="$(arg scan)"/>
    <arg name="manager" value="$(arg manager)"/>
    <arg name="mapper_config" value="$(arg mapper_config)"/>
    <arg name="localizer_config" value="$(arg localizer_config)"/>
    <arg name="map_file" value="$(arg map_file)"/>
    <arg name="mapper" value="$(arg mapper)"/>
    <arg name="use_sim_time" value="$(arg use_sim_time)"/>
  </include>
</launch>
