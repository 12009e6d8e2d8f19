#include "topo_em/rviz/state_trajectory_display.h"

#include <cmath>
#include <iterator>
#include <limits>
#include <vector>

#include <pluginlib/class_list_macros.hpp>
#include <rviz/properties/bool_property.h>
#include <rviz/properties/color_property.h>
#include <rviz/properties/enum_property.h>
#include <rviz/properties/float_property.h>
#include <rviz/properties/int_property.h>

namespace topo_em {
namespace rviz_plugins {
namespace {

enum ColourBy : int { kTodaysMap = 0, kStateAtTheTime = 1 };

}  // namespace

StateTrajectoryDisplay::StateTrajectoryDisplay() {
  topic_property_->setDescription("topo_em/State topic: the localizer's belief, one message per observation.");
  style_property_ = new rviz::EnumProperty("Style", "Squares", "How each point is drawn.", this, SLOT(updateStyle()));
  style_property_->addOption("Points", static_cast<int>(StateTrajectoryVisual::Style::kPoints));
  style_property_->addOption("Squares", static_cast<int>(StateTrajectoryVisual::Style::kSquares));
  style_property_->addOption("Spheres", static_cast<int>(StateTrajectoryVisual::Style::kSpheres));
  size_m_property_ = new rviz::FloatProperty("Size (m)", 0.15f, "Side of a square, diameter of a sphere [m].", this,
                                             SLOT(updateStyle()));
  size_m_property_->setMin(0.001f);
  size_m_property_->setMax(10.0f);
  size_px_property_ = new rviz::FloatProperty("Size (Pixels)", 4.0f, "Size of a point [pixels].", this,
                                              SLOT(updateStyle()));
  size_px_property_->setMin(1.0f);
  size_px_property_->setMax(64.0f);
  alpha_property_ = new rviz::FloatProperty("Alpha", 1.0f, "Opacity: 0 invisible, 1 opaque.", this,
                                            SLOT(updateAlpha()));
  alpha_property_->setMin(0.0f);
  alpha_property_->setMax(1.0f);
  history_property_ = new rviz::IntProperty("History Length", 10000,
                                            "Number of States kept and drawn, oldest dropped first; 0: unlimited.",
                                            this, SLOT(updateHistoryLength()));
  history_property_->setMin(0);
  history_property_->setMax(10000000);
  shade_property_ = new rviz::BoolProperty(
      "Shade By Belief", false,
      "Darken each point with the belief of its state: black-ish when uncertain, the state's colour when sure.",
      this, SLOT(updateColors()));
  legend_property_ = new rviz::Property("Legend", QVariant(),
                                        "State id -> colour, and the number of its points in the history.", this);
  legend_property_->setReadOnly(true);
  legend_property_->setShouldBeSaved(false);
  colour_by_property_ = new rviz::EnumProperty(
      "Colour By", "Today's Map",
      "Today's Map: each point in the state of the newest map that best explains its observation (a place the "
      "map found after the robot left it gets its colour too). State At The Time: the localizer's state then, read "
      "through the map's lineage (a removed state as the state it became).",
      this, SLOT(updateColors()));
  colour_by_property_->addOption("Today's Map", kTodaysMap);
  colour_by_property_->addOption("State At The Time", kStateAtTheTime);
}

StateTrajectoryDisplay::~StateTrajectoryDisplay() = default;

void StateTrajectoryDisplay::onInitialize() {
  StatePoseDisplay::onInitialize();
  visual_.reset(new StateTrajectoryVisual(scene_manager_, scene_node_));
  updateStyle();
  updateAlpha();
  ROS_INFO("topo_em StateTrajectoryDisplay '%s' initialised", qPrintable(getName()));
}

void StateTrajectoryDisplay::reset() {
  StatePoseDisplay::reset();
  history_.clear();
  points_dirty_ = legend_dirty_ = true;
}

void StateTrajectoryDisplay::classify(Sample* s) const {
  s->in_map = classifyInMap(s->features.get(), &s->map_id);
}

std::uint32_t StateTrajectoryDisplay::drawnId(const Sample& s) const {
  return colour_by_property_->getOptionInt() == kTodaysMap && s.in_map ? s.map_id : s.state_id;
}

void StateTrajectoryDisplay::processMap(const topo_em::TopoMap::ConstPtr& /*msg*/) {
  // The base's classifier holds the new map now: read every point in it again.
  for (Sample& s : history_) classify(&s);
  points_dirty_ = legend_dirty_ = true;
}

void StateTrajectoryDisplay::processState(const topo_em::State& msg, const Ogre::Vector3& position) {
  Sample s{position, msg.state_id, msg.probability, featuresOf(msg), false, 0};
  classify(&s);
  history_.push_back(s);
  trimHistory();
  points_dirty_ = legend_dirty_ = true;
}

void StateTrajectoryDisplay::trimHistory() {
  const int limit = history_property_->getInt();
  if (limit <= 0) return;
  while (history_.size() > static_cast<std::size_t>(limit)) history_.pop_front();
}

void StateTrajectoryDisplay::update(float /*wall_dt*/, float /*ros_dt*/) {
  noteClock();
  if (colorGeneration() != drawn_color_generation_) points_dirty_ = legend_dirty_ = true;
  // Redrawn at most once a frame, however many States arrived since.
  if (points_dirty_) redraw();
  const ros::WallTime now = ros::WallTime::now();
  if (legend_dirty_ && now - last_legend_update_ > ros::WallDuration(1.0)) {
    updateLegend();
    last_legend_update_ = now;
  }
}

void StateTrajectoryDisplay::redraw() {
  const bool shade = shade_property_->getBool();
  const float alpha = alpha_property_->getFloat();
  std::vector<rviz::PointCloud::Point> points(history_.size());
  std::size_t k = 0;
  for (const Sample& s : history_) {
    points[k].position = s.position;
    points[k].color = stateColor(drawnId(s), s.probability, shade, alpha);
    ++k;
  }
  visual_->setPoints(&points);
  drawn_color_generation_ = colorGeneration();
  points_dirty_ = false;
  context_->queueRender();
}

void StateTrajectoryDisplay::updateLegend() {
  // Points of a state a re-fit removed count for the state it became (the map's lineage).
  std::map<std::uint32_t, std::size_t> counts;
  for (const Sample& s : history_) ++counts[colorRegistry().resolve(drawnId(s))];
  for (auto it = legend_entries_.begin(); it != legend_entries_.end();) {
    if (counts.count(it->first) == 0) {
      delete it->second;
      it = legend_entries_.erase(it);
    } else {
      ++it;
    }
  }
  std::size_t removed = 0;
  for (const auto& entry : counts) {
    const std::uint32_t id = entry.first;
    const bool live = colorRegistry().life(id) == StateLife::kLive;
    removed += live ? 0 : 1;
    const Ogre::ColourValue c = stateColor(id, 1.0, false, 1.0f);
    const QColor color = QColor::fromRgbF(c.r, c.g, c.b);
    const QString name = QString("s%1%2: %3 points").arg(id).arg(live ? "" : " (removed)").arg(entry.second);
    auto found = legend_entries_.find(id);
    if (found == legend_entries_.end()) {
      auto* property = new rviz::ColorProperty(name, color, "");
      property->setReadOnly(true);
      found = legend_entries_.emplace(id, property).first;
      // Rows in id order, whatever order the states appeared in.
      legend_property_->addChild(property, static_cast<int>(std::distance(legend_entries_.begin(), found)));
    } else {
      if (found->second->getName() != name) found->second->setName(name);
      if (found->second->getColor() != color) found->second->setColor(color);
    }
    found->second->setDescription(QString("State %1, palette slot %2, %3 in this history")
                                      .arg(id)
                                      .arg(colorRegistry().slot(id))
                                      .arg(live ? "in the map" : "removed from the map"));
  }
  legend_dirty_ = false;
  setStatus(rviz::StatusProperty::Ok, "Points",
            QString("%1 points, %2 states (%3 removed)").arg(history_.size()).arg(counts.size()).arg(removed));
  // One log line per change of the state set, so a headless run can tell what was drawn.
  std::string summary;
  for (const auto& entry : counts)
    summary += (summary.empty() ? "" : " ") + QString("s%1%2").arg(entry.first)
                                                  .arg(colorRegistry().life(entry.first) == StateLife::kLive ? "" : "(removed)")
                                                  .toStdString();
  if (summary != logged_states_) {
    ROS_INFO("topo_em display '%s': trajectory in %zu states (%zu removed): %s", qPrintable(getName()),
             counts.size(), removed, summary.c_str());
    logged_states_ = summary;
  }
}

void StateTrajectoryDisplay::updateStyle() {
  const auto style = static_cast<StateTrajectoryVisual::Style>(style_property_->getOptionInt());
  const bool points = style == StateTrajectoryVisual::Style::kPoints;
  size_px_property_->setHidden(!points);
  size_m_property_->setHidden(points);
  if (!visual_) return;
  visual_->setStyle(style, points ? size_px_property_->getFloat() : size_m_property_->getFloat());
  points_dirty_ = true;
  context_->queueRender();
}

void StateTrajectoryDisplay::updateAlpha() {
  if (!visual_) return;
  visual_->setAlpha(alpha_property_->getFloat());
  points_dirty_ = true;
  context_->queueRender();
}

void StateTrajectoryDisplay::updateHistoryLength() {
  trimHistory();
  points_dirty_ = legend_dirty_ = true;
}

void StateTrajectoryDisplay::updateColors() { points_dirty_ = legend_dirty_ = true; }

}  // namespace rviz_plugins
}  // namespace topo_em

PLUGINLIB_EXPORT_CLASS(topo_em::rviz_plugins::StateTrajectoryDisplay, rviz::Display)
