<!-- topo_em on a Pioneer 3-AT with RosAria (amor-ros-pkg/rosaria) and a SICK LMS200/291
     (sicktoolbox_wrapper's sicklms: scan, frame laser). Start RosAria and sicklms first, then
       roslaunch topo_em pioneer3at_rosaria.launch [rear_sonar:=true] [sonar_format:=pointcloud2]
     Features: launch/config/robots/pioneer3at_rosaria*.yaml (the shipped features.yaml plus this robot's
     sensors: the sonar positions and headings of ARIA params/p3at.p); mapper and localizer: the
     shipped mapper.yaml / localizer.yaml (no per-robot tuning).
     RosAria publishes its sonar points in sonar_frame (the robot-centre frame) and no tf for it:
     this file publishes base_link -> sonar_frame (identity) unless sonar_tf:=false. -->
<launch>
  <arg name="rear_sonar" default="false" doc="true: 16 sonars (front 0-7 and rear 8-15); false: front 8"/>
  <arg name="sonar_format" default="pointcloud" doc="pointcloud: RosAria/sonar | pointcloud2: RosAria/sonar_pointcloud2"/>
  <arg name="rosaria" default="RosAria" doc="RosAria's node name: its topics are private (RosAria/sonar)"/>
  <arg name="scan" default="scan" doc="the SICK's LaserScan"/>
  <arg name="sonar_tf" default="true" doc="publish base_link -&gt; sonar_frame; false if your robot description does"/>
  <arg name="features_config" default="$(eval find('topo_em') + '/launch/config/robots/pioneer3at_rosaria' + ('_rear' if str(arg('rear_sonar')).lower() == 'true' else '') + ('_cloud2' if arg('sonar_format') == 'pointcloud2' else '') + '.yaml')" doc="the features nodelet's parameter file; default: this preset's (copy it to change publish_on or publish_rate)"/>
  <!-- As pipeline.launch: -->
  <arg name="manager" default="topo_em_manager" doc="the nodelet manager's name; the three nodelets load into it"/>
  <arg name="mapper_config" default="$(find topo_em)/launch/config/mapper.yaml" doc="the mapper nodelet's parameter file (the shipped one: no per-robot tuning)"/>
  <arg name="localizer_config" default="$(find topo_em)/launch/config/localizer.yaml" doc="the localizer nodelet's parameter file"/>
  <arg name="map_file" default="" doc="optional (default empty: the localizer follows the mapper); a saved map file: the localizer localises on it only"/>
  <arg name="mapper" default="true" doc="false: no mapper (with map_file)"/>
  <arg name="use_sim_time" default="false" doc="true when replaying a bag with its /clock"/>

  <remap from="RosAria/sonar" to="$(arg rosaria)/sonar"/>
  <remap from="RosAria/sonar_pointcloud2" to="$(arg rosaria)/sonar_pointcloud2"/>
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
  <node if="$(arg sonar_tf)" pkg="topo_em" type="static_tf" name="sonar_frame_tf" args="base_link sonar_frame"/>
</launch>
