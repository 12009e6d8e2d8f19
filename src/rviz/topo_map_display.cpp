#include "topo_em/rviz/topo_map_display.h"

#include <algorithm>
#include <set>
#include <string>
#include <vector>

#include <Eigen/Core>

#include <pluginlib/class_list_macros.hpp>
#include <rviz/properties/bool_property.h>
#include <rviz/properties/float_property.h>
#include <rviz/properties/int_property.h>

#include "topo_em/core/graph_edges.h"

namespace topo_em {
namespace rviz_plugins {
namespace {

// Arrows end just outside a node's halo; the two directions of a pair sit a quarter node apart.
constexpr double kEdgeRadiusPerNodeSize = 0.55;
constexpr double kSideOffsetPerNodeSize = 0.25;
constexpr double kMinWidthPerMaxWidth = 0.2;
// A state with no pose yet sits this many node sizes from its neighbour, drawn this translucent.
constexpr double kSpacingPerNodeSize = 2.5;
constexpr float kNoPoseAlpha = 0.35f;
// States kept to place the nodes (about 3 h at 10 Hz); beyond, the oldest are dropped.
constexpr std::size_t kMaxSamples = 100000;

}  // namespace

TopoMapDisplay::TopoMapDisplay() {
  topic_property_->setName("State Topic");
  topic_property_->setDescription(
      "topo_em/State topic: where the robot was in each state places the nodes; the newest one is highlighted.");
  const core::GraphEdgeParams rule;  // the defaults of the one edge rule
  min_share_property_ = new rviz::FloatProperty(
      "Edge Min Share", static_cast<float>(rule.min_share),
      "An edge i -> j is drawn when its soft transition count is at least this share of the count of leaving i "
      "(core::graphEdges; the offline plot uses the default).",
      this, SLOT(updateGraph()));
  min_share_property_->setMin(0.001f);
  min_share_property_->setMax(1.0f);
  min_count_property_ = new rviz::FloatProperty(
      "Edge Min Count", static_cast<float>(rule.min_count),
      "... and at least this soft count [transitions]: one pass from i to j adds about 1.", this, SLOT(updateGraph()));
  min_count_property_->setMin(0.0f);
  min_count_property_->setMax(1e6f);
  node_size_property_ = new rviz::FloatProperty("Node Size", 0.5f, "Diameter of a state's sphere [m].", this,
                                                SLOT(updateGraph()));
  node_size_property_->setMin(0.01f);
  node_size_property_->setMax(20.0f);
  max_width_property_ = new rviz::FloatProperty("Arrow Width", 0.3f,
                                                "Shaft diameter of an edge that takes all of its state's "
                                                "departures [m]; an arrow's width grows linearly with the edge's "
                                                "share of its state's departures, from a fifth of this at 0.",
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

TopoMapDisplay::~TopoMapDisplay() = default;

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
  samples_.clear();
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

void TopoMapDisplay::updateGraph() { dirty_ = true; }

std::uint32_t TopoMapDisplay::placedId(const Sample& s) const {
  std::uint32_t id = 0;
  return classifyInMap(s.features.get(), &id) ? id : colorRegistry().resolve(s.state_id);
}

void TopoMapDisplay::clearMap() {
  map_.reset();
  placement_.clear();
  deleteStatus("Edges");  // redraw() says "No usable TopoMap yet" under "Map"
  dirty_ = true;
}

void TopoMapDisplay::processMap(const topo_em::TopoMap::ConstPtr& msg) {
  map_ = msg;
  // Every position read in the new map: its observation's state there, else the state it
  // was at the time followed through the lineage.
  placement_.clear();
  for (const Sample& s : samples_) placement_.addPose(placedId(s), s.position);
  dirty_ = true;
}

void TopoMapDisplay::processState(const topo_em::State& msg, const Ogre::Vector3& position) {
  samples_.push_back({{position.x, position.y, position.z}, msg.state_id, featuresOf(msg)});
  if (samples_.size() > kMaxSamples) samples_.pop_front();
  const std::uint32_t id = placedId(samples_.back());
  placement_.addPose(id, samples_.back().position);
  if (!has_current_ || msg.header.stamp >= current_stamp_) {
    has_current_ = true;
    current_state_ = id;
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
  const bool have_counts = map.transition_counts.size() == n * n;

  const float node_size = node_size_property_->getFloat();
  const float max_width = max_width_property_->getFloat();
  // Unplaced states hang off their strongest neighbour by soft count (else by probability).
  const std::vector<NodeSpot> spots =
      placeNodes(ids, have_counts ? map.transition_counts : map.transitions, placement_, kSpacingPerNodeSize * node_size);

  core::GraphEdgeParams rule;
  rule.min_share = min_share_property_->getFloat();
  rule.min_count = min_count_property_->getFloat();
  std::vector<GraphLink> links;
  if (have_counts) {
    const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> counts(
        map.transition_counts.data(), static_cast<Eigen::Index>(n), static_cast<Eigen::Index>(n));
    for (const core::GraphEdge& e : core::graphEdges(counts, rule))
      links.push_back({static_cast<std::size_t>(e.from), static_cast<std::size_t>(e.to), e.share});
  }
  EdgeParams params;
  params.node_radius = kEdgeRadiusPerNodeSize * node_size;
  params.max_width = max_width;
  params.min_width = kMinWidthPerMaxWidth * max_width;
  params.side_offset = kSideOffsetPerNodeSize * node_size;
  const EdgeSet edge_set = transitionEdges(spots, links, params);
  const Ogre::Vector3 lift(0.0f, 0.0f, height_property_->getFloat());

  std::vector<NodeView> nodes;
  const bool highlight = highlight_property_->getBool();
  const std::size_t label_features = static_cast<std::size_t>(std::max(0, label_features_property_->getInt()));
  std::size_t without_poses = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const topo_em::TopoState& s = map.states[k];
    const NodeSpot& spot = spots[k];
    NodeView view;
    view.id = s.id;
    view.position = Ogre::Vector3(spot.position.x, spot.position.y, spot.position.z) + lift;
    view.color = stateColor(s.id, 1.0, false, 1.0f);
    view.label = nodeLabel(s.id, have_transitions ? map.transitions[k * n + k] : -1.0, map.feature_names,
                           map.feature_units, s.mean, label_features);
    if (!spot.has_poses) {
      ++without_poses;
      view.label += "\n(no pose yet)";
      view.alpha = kNoPoseAlpha;
    }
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

  QString text = QString("%1 states: %2 at their poses, %3 without a pose yet (beside a neighbour)")
                     .arg(n)
                     .arg(n - without_poses)
                     .arg(without_poses);
  if (last_map_rejected_)
    text += QString(", %1 of %2 maps rejected (a state id twice): showing the last good one")
                .arg(maps_rejected_)
                .arg(maps_received_);
  else if (maps_rejected_ > 0)
    text += QString(" (%1 of %2 maps rejected earlier: a state id twice)").arg(maps_rejected_).arg(maps_received_);
  setStatus(last_map_rejected_ ? rviz::StatusProperty::Warn : rviz::StatusProperty::Ok, "Map", text);
  QString t;
  if (!edge_set.error.empty()) {
    setStatus(rviz::StatusProperty::Error, "Edges", QString::fromStdString(edge_set.error));
  } else if (!have_counts) {
    t = "the map has no transition counts (a version-1 map file): no edges";
    setStatus(rviz::StatusProperty::Ok, "Edges", t);
  } else {
    t = QString("%1 drawn (core::graphEdges: >= %2 of a state's departures, >= %3 transitions)")
            .arg(edges.size())
            .arg(rule.min_share)
            .arg(rule.min_count);
    if (edge_set.too_close > 0) t += QString(", %1 between overlapping nodes").arg(edge_set.too_close);
    setStatus(rviz::StatusProperty::Ok, "Edges", t);
  }
  // One log line per change, so a headless run can tell what was drawn.
  const std::string summary = QString("%1; edges: %2").arg(text, t).toStdString();
  if (summary != logged_summary_) {
    ROS_INFO("topo_em display '%s': map %s", qPrintable(getName()), summary.c_str());
    logged_summary_ = summary;
  }
  context_->queueRender();
}

}  // namespace rviz_plugins
}  // namespace topo_em

PLUGINLIB_EXPORT_CLASS(topo_em::rviz_plugins::TopoMapDisplay, rviz::Display)
