#include "topo_em/rviz/topo_map_display.h"

#include <algorithm>
#include <set>
#include <string>
#include <vector>

#include <pluginlib/class_list_macros.hpp>
#include <rviz/properties/bool_property.h>
#include <rviz/properties/float_property.h>
#include <rviz/properties/int_property.h>
#include <rviz/properties/ros_topic_property.h>

namespace topo_em {
namespace rviz_plugins {
namespace {

// Arrows end just outside a node's halo; the two directions of a pair sit a quarter node apart.
constexpr double kEdgeRadiusPerNodeSize = 0.55;
constexpr double kSideOffsetPerNodeSize = 0.25;
constexpr double kMinWidthPerMaxWidth = 0.2;

}  // namespace

TopoMapDisplay::TopoMapDisplay() {
  topic_property_->setName("State Topic");
  topic_property_->setDescription(
      "topo_em/State topic: where the robot was in each state places the nodes; the newest one is highlighted.");
  map_topic_property_ = new rviz::RosTopicProperty(
      "Map Topic", "", QString::fromStdString(ros::message_traits::datatype<topo_em::TopoMap>()),
      "topo_em/TopoMap topic.", nullptr, SLOT(updateMapTopic()), this);
  addChild(map_topic_property_, 0);
  threshold_property_ = new rviz::FloatProperty("Transition Threshold", 0.05f,
                                                "Transitions i -> j (i != j) with probability above this are drawn.",
                                                this, SLOT(updateGraph()));
  threshold_property_->setMin(0.0f);
  threshold_property_->setMax(1.0f);
  node_size_property_ = new rviz::FloatProperty("Node Size", 0.5f, "Diameter of a state's sphere [m].", this,
                                                SLOT(updateGraph()));
  node_size_property_->setMin(0.01f);
  node_size_property_->setMax(20.0f);
  max_width_property_ = new rviz::FloatProperty("Arrow Width", 0.3f,
                                                "Shaft diameter of a transition of probability 1 [m]; an arrow's "
                                                "width grows linearly with its probability, from a fifth of "
                                                "this at probability 0.",
                                                this, SLOT(updateGraph()));
  max_width_property_->setMin(0.005f);
  max_width_property_->setMax(5.0f);
  height_property_ = new rviz::FloatProperty(
      "Height", 0.5f, "The graph is drawn this far above the robot's positions [m], clear of the trajectory.", this,
      SLOT(updateGraph()));
  height_property_->setMin(-100.0f);
  height_property_->setMax(100.0f);
  alpha_property_ = new rviz::FloatProperty("Alpha", 1.0f, "Opacity of nodes and arrows.", this, SLOT(updateGraph()));
  alpha_property_->setMin(0.0f);
  alpha_property_->setMax(1.0f);
  labels_property_ =
      new rviz::BoolProperty("Show Labels", true, "Label each node with its id and feature means.", this,
                             SLOT(updateGraph()));
  label_size_property_ = new rviz::FloatProperty("Label Size", 0.25f, "Character height of the labels [m].",
                                                 labels_property_, SLOT(updateGraph()), this);
  label_size_property_->setMin(0.01f);
  label_size_property_->setMax(5.0f);
  label_features_property_ = new rviz::IntProperty(
      "Label Features", 3, "Number of feature means printed in a label (the first ones of the map's order).",
      labels_property_, SLOT(updateGraph()), this);
  label_features_property_->setMin(0);
  label_features_property_->setMax(64);
  highlight_property_ = new rviz::BoolProperty("Highlight Current", true,
                                               "Put a halo around the state the newest State says is most likely.",
                                               this, SLOT(updateGraph()));
}

TopoMapDisplay::~TopoMapDisplay() { map_sub_.shutdown(); }

void TopoMapDisplay::onInitialize() {
  StatePoseDisplay::onInitialize();
  visual_.reset(new TopoMapVisual(scene_manager_, scene_node_));
  ROS_INFO("topo_em TopoMapDisplay '%s' initialised", qPrintable(getName()));
}

void TopoMapDisplay::reset() {
  StatePoseDisplay::reset();
  // The map itself has no frame and may be published rarely: keep it. The positions were in the
  // old fixed frame (or a history that a clock jump discarded).
  placement_.clear();
  has_current_ = false;
  current_stamp_ = ros::Time();
  if (visual_) visual_->clear();
  dirty_ = true;
}

void TopoMapDisplay::setTopic(const QString& topic, const QString& datatype) {
  if (datatype == QString::fromStdString(ros::message_traits::datatype<topo_em::TopoMap>()))
    map_topic_property_->setString(topic);
  else
    topic_property_->setString(topic);
}

void TopoMapDisplay::subscribe() {
  StatePoseDisplay::subscribe();
  if (!isEnabled()) return;
  const std::string topic = map_topic_property_->getTopicStd();
  if (topic.empty()) return;
  try {
    map_sub_ = update_nh_.subscribe(topic, 2, &TopoMapDisplay::onMap, this);
    setStatus(rviz::StatusProperty::Ok, "Map Topic", "OK");
  } catch (const ros::Exception& e) {
    setStatus(rviz::StatusProperty::Error, "Map Topic", QString("Error subscribing: ") + e.what());
  }
}

void TopoMapDisplay::unsubscribe() {
  map_sub_.shutdown();
  StatePoseDisplay::unsubscribe();
}

void TopoMapDisplay::updateMapTopic() {
  map_sub_.shutdown();
  map_.reset();
  maps_received_ = maps_rejected_ = 0;
  dirty_ = true;
  // Resubscribes both topics; the State history is kept (reset() is not called).
  subscribe();
}

void TopoMapDisplay::updateGraph() { dirty_ = true; }

void TopoMapDisplay::onMap(const topo_em::TopoMap::ConstPtr& msg) {
  if (!msg || !isEnabled()) return;
  ++maps_received_;
  std::vector<std::uint32_t> ids;
  ids.reserve(msg->states.size());
  for (const topo_em::TopoState& s : msg->states) ids.push_back(s.id);
  if (std::set<std::uint32_t>(ids.begin(), ids.end()).size() != ids.size()) {
    ++maps_rejected_;
    ROS_WARN_THROTTLE(10.0, "topo_em display '%s': TopoMap rejected: a state id appears twice",
                      qPrintable(getName()));
    dirty_ = true;  // the status tells
    return;
  }
  map_ = msg;
  noteClock();
  colorRegistry().applyMap(msg->header.stamp.toSec(), ids);
  placement_.retain(ids);
  dirty_ = true;
}

void TopoMapDisplay::processState(const topo_em::State& msg, const Ogre::Vector3& position) {
  placement_.addPose(msg.state_id, {position.x, position.y, position.z});
  if (!has_current_ || msg.header.stamp >= current_stamp_) {
    has_current_ = true;
    current_state_ = msg.state_id;
    current_stamp_ = msg.header.stamp;
  }
  dirty_ = true;
}

void TopoMapDisplay::update(float /*wall_dt*/, float /*ros_dt*/) {
  noteClock();
  if (colorGeneration() != drawn_color_generation_) dirty_ = true;
  // At most once a frame, however many States and maps arrived since.
  if (dirty_) redraw();
}

void TopoMapDisplay::redraw() {
  dirty_ = false;
  drawn_color_generation_ = colorGeneration();
  if (!visual_) return;
  if (!map_) {
    visual_->clear();
    setStatus(rviz::StatusProperty::Warn, "Map",
              QString("No usable TopoMap yet (%1 received, %2 rejected)").arg(maps_received_).arg(maps_rejected_));
    context_->queueRender();
    return;
  }
  const topo_em::TopoMap& map = *map_;
  const std::size_t n = map.states.size();
  std::vector<std::uint32_t> ids;
  ids.reserve(n);
  for (const topo_em::TopoState& s : map.states) ids.push_back(s.id);
  const bool have_transitions = map.transitions.size() == n * n;

  const float node_size = node_size_property_->getFloat();
  const float max_width = max_width_property_->getFloat();
  EdgeParams params;
  params.threshold = threshold_property_->getFloat();
  params.node_radius = kEdgeRadiusPerNodeSize * node_size;
  params.max_width = max_width;
  params.min_width = kMinWidthPerMaxWidth * max_width;
  params.side_offset = kSideOffsetPerNodeSize * node_size;
  const EdgeSet edge_set = transitionEdges(ids, map.transitions, placement_, params);
  const Ogre::Vector3 lift(0.0f, 0.0f, height_property_->getFloat());

  std::vector<NodeView> nodes;
  const bool highlight = highlight_property_->getBool();
  const std::size_t label_features = static_cast<std::size_t>(std::max(0, label_features_property_->getInt()));
  for (std::size_t k = 0; k < n; ++k) {
    const topo_em::TopoState& s = map.states[k];
    Point3 c;
    if (!placement_.centroid(s.id, &c)) continue;
    NodeView view;
    view.id = s.id;
    view.position = Ogre::Vector3(c.x, c.y, c.z) + lift;
    view.color = stateColor(s.id, 1.0, false, 1.0f);
    view.label = nodeLabel(s.id, have_transitions ? map.transitions[k * n + k] : -1.0, map.feature_names,
                           map.feature_units, s.mean, label_features);
    view.current = highlight && has_current_ && s.id == current_state_;
    nodes.push_back(view);
  }
  std::vector<EdgeView> edges;
  edges.reserve(edge_set.edges.size());
  for (const TransitionEdge& e : edge_set.edges) {
    EdgeView view;
    view.from = e.from;
    view.to = e.to;
    view.start = Ogre::Vector3(e.start.x, e.start.y, e.start.z) + lift;
    view.end = Ogre::Vector3(e.end.x, e.end.y, e.end.z) + lift;
    view.width = static_cast<float>(e.width);
    view.color = stateColor(e.from, 1.0, false, 1.0f);
    edges.push_back(view);
  }
  GraphStyle style;
  style.node_size = node_size;
  style.label_size = label_size_property_->getFloat();
  style.alpha = alpha_property_->getFloat();
  style.show_labels = labels_property_->getBool();
  visual_->update(nodes, edges, style);

  QString text = QString("%1 states, %2 placed").arg(n).arg(nodes.size());
  if (maps_rejected_ > 0)
    text += QString(", %1 of %2 maps rejected (a state id twice): showing the last good one")
                .arg(maps_rejected_)
                .arg(maps_received_);
  setStatus(maps_rejected_ > 0 ? rviz::StatusProperty::Warn : rviz::StatusProperty::Ok, "Map", text);
  if (!edge_set.error.empty()) {
    setStatus(rviz::StatusProperty::Error, "Transitions", QString::fromStdString(edge_set.error));
  } else {
    QString t = QString("%1 drawn, %2 at or below threshold").arg(edges.size()).arg(edge_set.below_threshold);
    if (edge_set.unplaced > 0) t += QString(", %1 to or from unplaced states").arg(edge_set.unplaced);
    if (edge_set.too_close > 0) t += QString(", %1 between overlapping nodes").arg(edge_set.too_close);
    if (edge_set.non_finite > 0) t += QString(", %1 not finite (bad map)").arg(edge_set.non_finite);
    setStatus(edge_set.non_finite > 0 ? rviz::StatusProperty::Warn : rviz::StatusProperty::Ok, "Transitions", t);
  }
  context_->queueRender();
}

}  // namespace rviz_plugins
}  // namespace topo_em

PLUGINLIB_EXPORT_CLASS(topo_em::rviz_plugins::TopoMapDisplay, rviz::Display)
