// rviz display "topo_em/TopoMap" (paper Figure 1): the topological map as a graph. Every state
// of the map is a node: at the centroid of the robot's positions while it was the most likely
// state (the map has no metric information; each position counts for the state of today's map
// that best explains its observation, or without one for the successor of its state), or, with no position yet, beside its strongest neighbour, translucent and
// labelled "(no pose yet)". The graph's edges (core::graphEdges, the rule of the offline plot)
// are arrows whose width follows the edge's share of the state's departures; the current state
// has a halo.
#pragma once

#ifndef Q_MOC_RUN
#include <cstdint>
#include <deque>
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
  void processMap(const topo_em::TopoMap::ConstPtr& msg) override;
  void clearMap() override;

 private Q_SLOTS:
  void updateGraph();

 private:
  void redraw();

  rviz::FloatProperty* min_share_property_;
  rviz::FloatProperty* min_count_property_;
  rviz::FloatProperty* node_size_property_;
  rviz::FloatProperty* max_width_property_;
  rviz::FloatProperty* height_property_;
  rviz::FloatProperty* alpha_property_;
  rviz::BoolProperty* labels_property_;
  rviz::FloatProperty* label_size_property_;
  rviz::IntProperty* label_features_property_;
  rviz::BoolProperty* highlight_property_;

  topo_em::TopoMap::ConstPtr map_;
  // Every State drawn (the newest kMaxSamples): where the robot was and what it observed, so
  // the nodes are placed anew in each map; placement_ is their centroids per state.
  struct Sample {
    Point3 position;  // fixed frame [m]
    std::uint32_t state_id;
    std::shared_ptr<const Features> features;
  };
  std::uint32_t placedId(const Sample& s) const;
  std::deque<Sample> samples_;
  NodePlacement placement_;
  bool has_current_ = false;
  std::uint32_t current_state_ = 0;
  ros::Time current_stamp_;
  std::unique_ptr<TopoMapVisual> visual_;
  bool dirty_ = false;
  std::uint64_t drawn_color_generation_ = 0;
  std::string logged_summary_;  // the last "N states ..." line logged (the headless check reads it)
};

}  // namespace rviz_plugins
}  // namespace topo_em
