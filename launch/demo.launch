<!-- Replays a bag (e.g. the simulator's, with /clock) through the pipeline with sim time.
     roslaunch topo_em demo.launch bag:=out/demo/paper.bag rviz:=true
     Ends when the bag ends; with rviz:=true it ends when rviz is closed instead, so the final
     map stays on screen. With map_file set the mapper saves its map then. -->
<launch>
  <arg name="bag" doc="the bag to replay, with its /clock (e.g. the simulator's)"/>
  <arg name="rviz" default="false" doc="true: rviz with rviz/topo_em.rviz; the launch then ends when rviz is closed"/>
  <arg name="rate" default="1.0" doc="playback speed factor"/>
  <arg name="map_file" default="" doc="optional: where the mapper saves the map on shutdown (default empty: not saved)"/>
  <!-- The demo is the paper's experiment: it runs the paper preset (the paper's 4-vector and
       mapper settings); config_dir:=$(find topo_em)/launch/config runs the shipped files. -->
  <arg name="config_dir" default="$(find topo_em)/launch/config/paper" doc="directory of the three nodelets' parameter files (features.yaml, mapper.yaml, localizer.yaml): the shipped launch/config, or a preset with the same three files (launch/config/paper: the paper's 4-vector and its mapper settings)"/>
  <arg name="mapper_config" default="$(arg config_dir)/mapper.yaml" doc="the mapper nodelet's parameter file"/>

  <include file="$(find topo_em)/launch/pipeline.launch">
    <arg name="use_sim_time" value="true"/>
    <arg name="config_dir" value="$(arg config_dir)"/>
    <arg name="mapper_config" value="$(arg mapper_config)"/>
  </include>
  <param name="topo_mapper/map_file" value="$(arg map_file)"/>
  <param name="topo_mapper/save_map_on_shutdown" value="true" if="$(eval map_file != '')"/>

  <!-- The simulator's bags carry /clock: played as recorded, no -clock flag. -->
  <node pkg="rosbag" type="play" name="player" args="--quiet -r $(arg rate) $(arg bag)" required="$(eval not rviz)"/>
  <node if="$(arg rviz)" pkg="rviz" type="rviz" name="rviz" args="-d $(find topo_em)/rviz/topo_em.rviz" required="true"/>
</launch>
