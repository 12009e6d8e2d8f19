<library path="lib/libtopo_em_nodelets">
  <class name="topo_em/features" type="topo_em::FeaturesNodelet" base_class_type="nodelet::Nodelet">
    <description>LaserScan and sonar (Range / PointCloud / PointCloud2) to Observation: windowed mean and
      variance of the free area each sensor sees; missing features when a sensor is absent or stale.</description>
  </class>
  <class name="topo_em/mapper" type="topo_em::MapperNodelet" base_class_type="nodelet::Nodelet">
    <description>Observation to a latched TopoMap: online dynamic EM (states come and go by the entropy rule)
      and the transition probabilities between states. Map save/load services.</description>
  </class>
  <class name="topo_em/localizer" type="topo_em::LocalizerNodelet" base_class_type="nodelet::Nodelet">
    <description>TopoMap + Observation to State: HMM forward filter (current place and belief).</description>
  </class>
</library>
