<!-- topo_em pipeline: features -> mapper -> localizer, three nodelets in one manager.
     Topics are relative to the launch namespace; remap scan/sonar to your robot's (the arguments' docs: roslaunch's ros-args option). -->
<launch>
  <arg name="manager" default="topo_em_manager" doc="the nodelet manager's name; the three nodelets load into it"/>
  <arg name="scan" default="scan" doc="sensor_msgs/LaserScan topic"/>
  <arg name="sonar" default="sonar" doc="sonar topic: PointCloud, PointCloud2 or Range, as features.yaml says"/>
  <arg name="config_dir" default="$(find topo_em)/launch/config" doc="directory of the three nodelets' parameter files (features.yaml, mapper.yaml, localizer.yaml): the shipped launch/config, or a preset with the same three files (launch/config/paper: the paper's 4-vector and its mapper settings)"/>
  <arg name="features_config" default="$(arg config_dir)/features.yaml" doc="the features nodelet's parameter file"/>
  <arg name="mapper_config" default="$(arg config_dir)/mapper.yaml" doc="the mapper nodelet's parameter file"/>
  <arg name="localizer_config" default="$(arg config_dir)/localizer.yaml" doc="the localizer nodelet's parameter file"/>
  <arg name="map_file" default="" doc="optional (default empty: the localizer follows the mapper); a saved map file: the localizer localises on it only"/>
  <arg name="mapper" default="true" doc="false: no mapper (with map_file)"/>
  <arg name="use_sim_time" default="false" doc="true when replaying a bag with its /clock"/>
  <arg name="manager_prefix" default="$(optenv TOPO_EM_NODELET_PREFIX)" doc="put before the manager's command line, e.g. 'env LD_PRELOAD=...' (scripts/sanitize.sh); optional: default $TOPO_EM_NODELET_PREFIX, empty when unset"/>

  <param name="/use_sim_time" value="$(arg use_sim_time)"/>
  <env name="ROSCONSOLE_STDOUT_LINE_BUFFERED" value="1"/>

  <node pkg="nodelet" type="nodelet" name="$(arg manager)" args="manager" output="screen" launch-prefix="$(arg manager_prefix)">
    <param name="num_worker_threads" value="4"/>
  </node>

  <node pkg="nodelet" type="nodelet" name="topo_features" args="load topo_em/features $(arg manager)" output="screen">
    <rosparam command="load" file="$(arg features_config)"/>
    <remap from="scan" to="$(arg scan)"/>
    <remap from="sonar" to="$(arg sonar)"/>
  </node>

  <node if="$(arg mapper)" pkg="nodelet" type="nodelet" name="topo_mapper" args="load topo_em/mapper $(arg manager)" output="screen">
    <rosparam command="load" file="$(arg mapper_config)"/>
  </node>

  <node pkg="nodelet" type="nodelet" name="topo_localizer" args="load topo_em/localizer $(arg manager)" output="screen">
    <rosparam command="load" file="$(arg localizer_config)"/>
    <param name="map_file" value="$(arg map_file)"/>
    <!-- Localisation only, no mapper: the localizer publishes the saved map on topo_map for rviz. -->
    <param name="publish_map" value="$(eval arg('map_file') != '' and str(arg('mapper')).lower() == 'false')"/>
  </node>
</launch>
