<!-- topo_em on a robot with a sonar ring and no laser:
       roslaunch topo_em sonar_only.launch sonar:=/your/sonar
     Features: launch/config/robots/sonar_only.yaml (the shipped features.yaml with its sonar
     only, sonar_area_mean and sonar_area_variance, an Observation per ring firing); the ring
     there is the shipped 16-sonar one: copy the file and put your robot's transducers in it
     (features_config:=FILE). Mapper and localizer: the shipped ones (no per-robot tuning). -->
<launch>
  <arg name="sonar" default="sonar" doc="sensor_msgs/PointCloud, one point per echo, base_link"/>
  <arg name="features_config" default="$(find topo_em)/launch/config/robots/sonar_only.yaml" doc="the features nodelet's parameter file"/>
  <!-- As pipeline.launch: -->
  <arg name="manager" default="topo_em_manager" doc="the nodelet manager's name; the three nodelets load into it"/>
  <arg name="mapper_config" default="$(find topo_em)/launch/config/mapper.yaml" doc="the mapper nodelet's parameter file (the shipped one: no per-robot tuning)"/>
  <arg name="localizer_config" default="$(find topo_em)/launch/config/localizer.yaml" doc="the localizer nodelet's parameter file"/>
  <arg name="map_file" default="" doc="optional (default empty: the localizer follows the mapper); a saved map file: the localizer localises on it only"/>
  <arg name="mapper" default="true" doc="false: no mapper (with map_file)"/>
  <arg name="use_sim_time" default="false" doc="true when replaying a bag with its /clock"/>

  <include file="$(find topo_em)/launch/pipeline.launch">
    <arg name="features_config" value="$(arg features_config)"/>
    <arg name="sonar" value="$(arg sonar)"/>
    <arg name="manager" value="$(arg manager)"/>
    <arg name="mapper_config" value="$(arg mapper_config)"/>
    <arg name="localizer_config" value="$(arg localizer_config)"/>
    <arg name="map_file" value="$(arg map_file)"/>
    <arg name="mapper" value="$(arg mapper)"/>
    <arg name="use_sim_time" value="$(arg use_sim_time)"/>
  </include>
</launch>
