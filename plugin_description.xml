<library path="lib/libtopo_em_rviz">
  <class name="topo_em/StateTrajectory"
         type="topo_em::rviz_plugins::StateTrajectoryDisplay"
         base_class_type="rviz::Display">
    <description>
      The robot's path, each point coloured by the most likely topological state at that time
      (topo_em/State), placed through tf at the State's stamp.
    </description>
    <message_type>topo_em/State</message_type>
  </class>
  <class name="topo_em/TopoMap"
         type="topo_em::rviz_plugins::TopoMapDisplay"
         base_class_type="rviz::Display">
    <description>
      The topological map (topo_em/TopoMap) as a graph: each state a node at the centroid of the
      robot's positions while in it, labelled with its feature means; edges as arrows whose width
      follows their share of their state's departures; the current state highlighted.
    </description>
    <message_type>topo_em/TopoMap</message_type>
  </class>
</library>
