// rviz display "topo_em/StateTrajectory" (paper Figure 5, right): the robot's path, each point
// coloured by the most likely topological state at that time, read in today's map: a point of a
// state a re-fit removed takes the colour of the state it became (the TopoMap's lineage); grey
// only when that place disappeared from the map.
#pragma once

#ifndef Q_MOC_RUN
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <string>

#include "topo_em/rviz/state_pose_display.h"
#include "topo_em/rviz/state_trajectory_visual.h"
#endif

namespace rviz {
class BoolProperty;
class ColorProperty;
class EnumProperty;
class FloatProperty;
class IntProperty;
class Property;
}  // namespace rviz

namespace topo_em {
namespace rviz_plugins {

class StateTrajectoryDisplay : public StatePoseDisplay {
  Q_OBJECT
 public:
  StateTrajectoryDisplay();
  ~StateTrajectoryDisplay() override;

  void onInitialize() override;
  void reset() override;
  void update(float wall_dt, float ros_dt) override;

 protected:
  void processState(const topo_em::State& msg, const Ogre::Vector3& position) override;
  void processMap(const topo_em::TopoMap::ConstPtr& msg) override;

 private Q_SLOTS:
  void updateStyle();
  void updateAlpha();
  void updateHistoryLength();
  void updateColors();

 private:
  struct Sample {
    Ogre::Vector3 position;  // fixed frame [m]
    std::uint32_t state_id;
    double probability;  // belief of state_id [1]
    std::shared_ptr<const Features> features;  // the State's Observation, when it was seen
    bool in_map = false;      // map_id is set: the state of the newest map that explains it
    std::uint32_t map_id = 0;
  };

  void classify(Sample* s) const;
  // The id a sample is drawn as: today's map's state (Colour By "Today's Map", when its
  // Observation was seen), else the state at the time (read through the lineage).
  std::uint32_t drawnId(const Sample& s) const;
  void trimHistory();
  void redraw();
  void updateLegend();

  rviz::EnumProperty* style_property_;
  rviz::FloatProperty* size_m_property_;
  rviz::FloatProperty* size_px_property_;
  rviz::FloatProperty* alpha_property_;
  rviz::IntProperty* history_property_;
  rviz::BoolProperty* shade_property_;
  rviz::Property* legend_property_;
  rviz::EnumProperty* colour_by_property_;
  std::map<std::uint32_t, rviz::ColorProperty*> legend_entries_;

  std::deque<Sample> history_;
  std::unique_ptr<StateTrajectoryVisual> visual_;
  bool points_dirty_ = false;
  bool legend_dirty_ = false;
  std::uint64_t drawn_color_generation_ = 0;
  ros::WallTime last_legend_update_;
  std::string logged_states_;
};

}  // namespace rviz_plugins
}  // namespace topo_em
