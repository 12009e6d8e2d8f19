// rviz display "topo_em/TopoMap" (paper Figure 1): the topological map as a graph. A state is a
// node at the centroid of the robot's positions while it was the most likely state (the map has
// no metric information); a transition above a threshold is an arrow whose width follows its
// probability; the current state has a halo.
#pragma once

#ifndef Q_MOC_RUN
#include <cstdint>
#include <memory>

#include <topo_em/TopoMap.h>

#include "topo_em/rviz/node_placement.h"
#include "topo_em/rviz/state_pose_display.h"
#include "topo_em/rviz/topo_map_visual.h"
#endif

namespace rviz {
class BoolProperty;
class FloatProperty;
class IntProperty;
class RosTopicProperty;
}  // namespace rviz

namespace topo_em {
namespace rviz_plugins {

class TopoMapDisplay : public StatePoseDisplay {
  Q_OBJECT
 public:
  TopoMapDisplay();
  ~TopoMapDisplay() override;

  void onInitialize() override;
  void reset() override;
  void update(float wall_dt, float ros_dt) override;
  // "Add by topic": a TopoMap topic sets the map topic, a State topic the state topic.
  void setTopic(const QString& topic, const QString& datatype) override;

 protected:
  void processState(const topo_em::State& msg, const Ogre::Vector3& position) override;
  void subscribe() override;
  void unsubscribe() override;

 private Q_SLOTS:
  void updateMapTopic();
  void updateGraph();

 private:
  void onMap(const topo_em::TopoMap::ConstPtr& msg);
  void redraw();

  rviz::RosTopicProperty* map_topic_property_;
  rviz::FloatProperty* threshold_property_;
  rviz::FloatProperty* node_size_property_;
  rviz::FloatProperty* max_width_property_;
  rviz::FloatProperty* height_property_;
  rviz::FloatProperty* alpha_property_;
  rviz::BoolProperty* labels_property_;
  rviz::FloatProperty* label_size_property_;
  rviz::IntProperty* label_features_property_;
  rviz::BoolProperty* highlight_property_;

  ros::Subscriber map_sub_;
  topo_em::TopoMap::ConstPtr map_;
  NodePlacement placement_;
  bool has_current_ = false;
  std::uint32_t current_state_ = 0;
  ros::Time current_stamp_;
  std::unique_ptr<TopoMapVisual> visual_;
  bool dirty_ = false;
  std::uint64_t drawn_color_generation_ = 0;
  std::size_t maps_received_ = 0;
  std::size_t maps_rejected_ = 0;
};

}  // namespace rviz_plugins
}  // namespace topo_em
