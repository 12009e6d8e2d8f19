#include "topo_em/rviz/state_pose_display.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>

#include <boost/make_shared.hpp>
#include <rviz/frame_manager.h>
#include <rviz/properties/enum_property.h>
#include <rviz/properties/ros_topic_property.h>
#include <rviz/properties/tf_frame_property.h>
#include <rviz/validate_floats.h>

namespace topo_em {
namespace rviz_plugins {

std::shared_ptr<StateColorRegistry> sharedColorRegistry(const std::string& state_topic) {
  static std::mutex mutex;
  static std::map<std::string, std::weak_ptr<StateColorRegistry>> registries;
  std::lock_guard<std::mutex> lock(mutex);
  std::weak_ptr<StateColorRegistry>& entry = registries[state_topic];
  std::shared_ptr<StateColorRegistry> registry = entry.lock();
  if (!registry) {
    registry = std::make_shared<StateColorRegistry>();
    entry = registry;
  }
  return registry;
}

namespace {

// Observations kept to meet their States (which wait for tf): ~50 s at 10 Hz.
constexpr std::size_t kRecentObservations = 500;

// "" when the State can be drawn, otherwise why not.
std::string stateProblem(const topo_em::State& msg) {
  if (msg.belief.size() != msg.state_ids.size()) return "belief and state_ids differ in size";
  if (std::find(msg.state_ids.begin(), msg.state_ids.end(), msg.state_id) == msg.state_ids.end())
    return "state_id is not among state_ids";
  if (!std::isfinite(msg.probability)) return "probability is not finite";
  for (double b : msg.belief)
    if (!std::isfinite(b)) return "belief has a non-finite value";
  return "";
}

}  // namespace

StatePoseDisplay::StatePoseDisplay() : colors_(sharedColorRegistry("")) {
  base_frame_property_ = new rviz::TfFrameProperty(
      "Base Frame", "base_link",
      "Robot frame whose origin is the robot's position. Each State waits until the transform fixed frame <- "
      "this frame is known at the State's stamp. Empty: the frame_id of each State.",
      this, nullptr, false, SLOT(updateBaseFrame()), this);
  palette_property_ = new rviz::EnumProperty(
      "Color Scheme", QString::fromStdString(Palette::name(PaletteId::kExtended)),
      "Colour-blind-safe palette of the states. A state keeps its colour while it is in the map; removed states "
      "are grey. Use the same scheme in every topo_em display so that colours match.",
      this, SLOT(updatePalette()), this);
  for (PaletteId id : Palette::all()) palette_property_->addOptionStd(Palette::name(id), static_cast<int>(id));
  map_topic_property_ = new rviz::RosTopicProperty(
      "Map Topic", "", QString::fromStdString(ros::message_traits::datatype<topo_em::TopoMap>()),
      "topo_em/TopoMap topic. Its lineage says which state a removed one became, so past points and nodes are "
      "drawn in today's states; empty: removed states are grey.",
      nullptr, SLOT(updateMapTopic()), this);
  addChild(map_topic_property_, 0);
  observation_topic_property_ = new rviz::RosTopicProperty(
      "Observation Topic", "", QString::fromStdString(ros::message_traits::datatype<topo_em::Observation>()),
      "topo_em/Observation topic: each State's observation, kept to read the history in today's map (the state of "
      "the newest map that best explains it); empty: the state at the time, through the lineage.",
      nullptr, SLOT(updateObservationTopic()), this);
  addChild(observation_topic_property_, 1);
}

StatePoseDisplay::~StatePoseDisplay() {
  state_sub_.shutdown();
  map_sub_.shutdown();
  observation_sub_.shutdown();
}

void StatePoseDisplay::onInitialize() {
  MFDClass::onInitialize();
  base_frame_property_->setFrameManager(context_->getFrameManager());
}

void StatePoseDisplay::reset() {
  MFDClass::reset();
  recent_.clear();
  states_used_ = states_empty_ = states_malformed_ = pose_failures_ = 0;
  std::lock_guard<std::mutex> lock(status_log_mutex_);
  logged_levels_.clear();
}

void StatePoseDisplay::setStatus(rviz::StatusProperty::Level level, const QString& name, const QString& text) {
  {
    std::lock_guard<std::mutex> lock(status_log_mutex_);
    const auto it = logged_levels_.find(name);
    const rviz::StatusProperty::Level previous = it == logged_levels_.end() ? rviz::StatusProperty::Ok : it->second;
    if (level != previous) {
      if (level == rviz::StatusProperty::Error)
        ROS_ERROR("topo_em display '%s': status %s: %s", qPrintable(getName()), qPrintable(name), qPrintable(text));
      else if (level == rviz::StatusProperty::Warn)
        ROS_WARN("topo_em display '%s': status %s: %s", qPrintable(getName()), qPrintable(name), qPrintable(text));
      logged_levels_[name] = level;
    }
  }
  MFDClass::setStatus(level, name, text);
}

void StatePoseDisplay::subscribe() {
  if (!isEnabled()) return;
  subscribeMap();
  subscribeObservations();
  const std::string topic = topic_property_->getTopicStd();
  if (topic.empty()) return;  // as rviz's own displays: nothing to subscribe yet
  try {
    const std::string key = ros::names::resolve(topic);
    if (key != colors_key_) {
      colors_ = sharedColorRegistry(key);
      colors_key_ = key;
    }
    const ros::TransportHints hints =
        unreliable_property_->getBool() ? ros::TransportHints().unreliable() : ros::TransportHints().reliable();
    // Our own subscriber instead of the base's: each State is relabelled with the base frame
    // before it enters the tf filter.
    state_sub_ = update_nh_.subscribe(topic, static_cast<std::uint32_t>(queue_size_property_->getInt()),
                                      &StatePoseDisplay::onRawState, this, hints);
    setStatus(rviz::StatusProperty::Ok, "Topic", "OK");
  } catch (const ros::Exception& e) {
    setStatus(rviz::StatusProperty::Error, "Topic", QString("Error subscribing: ") + e.what());
  }
}

void StatePoseDisplay::unsubscribe() {
  state_sub_.shutdown();
  map_sub_.shutdown();
  observation_sub_.shutdown();
  MFDClass::unsubscribe();
}

void StatePoseDisplay::subscribeMap() {
  map_sub_.shutdown();
  if (!isEnabled()) return;
  const std::string topic = map_topic_property_->getTopicStd();
  if (topic.empty()) return;
  try {
    // Latched, one per re-fit: a queue of 10 holds every map of a burst, so no lineage is lost.
    map_sub_ = update_nh_.subscribe(topic, 10, &StatePoseDisplay::onMap, this);
    setStatus(rviz::StatusProperty::Ok, "Map Topic", "OK");
  } catch (const ros::Exception& e) {
    setStatus(rviz::StatusProperty::Error, "Map Topic", QString("Error subscribing: ") + e.what());
  }
}

void StatePoseDisplay::subscribeObservations() {
  observation_sub_.shutdown();
  if (!isEnabled()) return;
  const std::string topic = observation_topic_property_->getTopicStd();
  if (topic.empty()) return;
  try {
    observation_sub_ = update_nh_.subscribe(topic, 100, &StatePoseDisplay::onObservation, this);
    setStatus(rviz::StatusProperty::Ok, "Observation Topic", "OK");
  } catch (const ros::Exception& e) {
    setStatus(rviz::StatusProperty::Error, "Observation Topic", QString("Error subscribing: ") + e.what());
  }
}

void StatePoseDisplay::updateObservationTopic() {
  recent_.clear();
  subscribeObservations();
}

void StatePoseDisplay::onObservation(const topo_em::Observation::ConstPtr& msg) {
  if (!msg) return;
  auto names = std::make_shared<std::vector<std::string>>();
  auto f = std::make_shared<Features>();
  for (const topo_em::Feature& feature : msg->features) {
    names->push_back(feature.name);
    f->values.push_back(feature.missing || !std::isfinite(feature.value) ? std::numeric_limits<double>::quiet_NaN()
                                                                         : feature.value);
  }
  if (!last_names_ || *last_names_ != *names) last_names_ = names;
  f->names = last_names_;
  recent_.emplace_back(msg->header.stamp, f);
  while (recent_.size() > kRecentObservations) recent_.pop_front();
}

std::shared_ptr<const StatePoseDisplay::Features> StatePoseDisplay::featuresOf(const topo_em::State& msg) const {
  for (auto it = recent_.rbegin(); it != recent_.rend(); ++it)
    if (it->first == msg.header.stamp) return it->second;
  return nullptr;
}

bool StatePoseDisplay::classifyInMap(const Features* f, std::uint32_t* id) const {
  return f && classifier_.classify(*f->names, f->values, id);
}

void StatePoseDisplay::updateMapTopic() {
  maps_received_ = maps_rejected_ = 0;
  last_map_rejected_ = false;
  classifier_.clear();
  clearMap();
  deleteStatus("Map Topic");
  subscribeMap();
  if (context_) context_->queueRender();
}

void StatePoseDisplay::onMap(const topo_em::TopoMap::ConstPtr& msg) {
  if (!msg || !isEnabled()) return;
  ++maps_received_;
  std::vector<std::uint32_t> ids;
  ids.reserve(msg->states.size());
  for (const topo_em::TopoState& st : msg->states) ids.push_back(st.id);
  if (std::set<std::uint32_t>(ids.begin(), ids.end()).size() != ids.size()) {
    ++maps_rejected_;
    last_map_rejected_ = true;
    ROS_WARN_THROTTLE(10.0, "topo_em display '%s': TopoMap rejected: a state id appears twice", qPrintable(getName()));
    return;
  }
  last_map_rejected_ = false;
  std::vector<IdLineage> lineage;
  for (const topo_em::LineageEntry& e : msg->lineage)
    if (std::isfinite(e.fraction)) lineage.push_back({e.old_id, e.new_id, e.fraction});
  noteClock();
  colors_->applyMap(msg->header.stamp.toSec(), ids, lineage);
  std::vector<double> weights;
  std::vector<std::vector<double>> means, covariances;
  for (const topo_em::TopoState& st : msg->states) {
    weights.push_back(st.weight);
    means.push_back(st.mean);
    covariances.push_back(st.covariance);
  }
  if (!classifier_.setMap(msg->feature_names, ids, weights, means, covariances).empty()) classifier_.clear();
  processMap(msg);
}

void StatePoseDisplay::onRawState(const topo_em::State::ConstPtr& msg) {
  if (!msg || !tf_filter_) return;
  const std::string base = base_frame_property_->getFrameStd();
  if (base.empty() || base == msg->header.frame_id) {
    tf_filter_->add(msg);
    return;
  }
  const boost::shared_ptr<topo_em::State> relabelled = boost::make_shared<topo_em::State>(*msg);
  relabelled->header.frame_id = base;
  tf_filter_->add(relabelled);
}

void StatePoseDisplay::processMessage(const topo_em::State::ConstPtr& msg) {
  noteClock();
  if (msg->belief.empty() && msg->state_ids.empty()) {
    ++states_empty_;
    updateMessageStatus();
    return;
  }
  const std::string problem = stateProblem(*msg);
  if (!problem.empty()) {
    ++states_malformed_;
    ROS_WARN_THROTTLE(10.0, "topo_em display '%s': State ignored: %s", qPrintable(getName()), problem.c_str());
    updateMessageStatus();
    return;
  }
  colors_->applyMap(msg->map_stamp.toSec(), msg->state_ids);
  Ogre::Vector3 position;
  Ogre::Quaternion orientation;
  if (!context_->getFrameManager()->getTransform(msg->header.frame_id, msg->header.stamp, position, orientation) ||
      !rviz::validateFloats(position)) {
    ++pose_failures_;
    updateMessageStatus();
    return;
  }
  ++states_used_;
  processState(*msg, position);
  const ros::WallTime now = ros::WallTime::now();
  if (now - last_status_update_ > ros::WallDuration(1.0)) updateMessageStatus();
}

void StatePoseDisplay::updateMessageStatus() {
  QString text = QString::number(states_used_) + " States drawn";
  if (states_empty_ > 0) text += QString(", %1 without a map skipped").arg(states_empty_);
  if (states_malformed_ > 0)
    text += QString(", %1 malformed ignored (sizes disagree or state_id not in state_ids)").arg(states_malformed_);
  if (pose_failures_ > 0) text += QString(", %1 without a pose").arg(pose_failures_);
  const bool bad = states_malformed_ > 0 || pose_failures_ > 0;
  setStatus(bad ? rviz::StatusProperty::Warn : rviz::StatusProperty::Ok, "States", text);
  last_status_update_ = ros::WallTime::now();
}

Ogre::ColourValue StatePoseDisplay::stateColor(std::uint32_t id, double probability, bool shade,
                                               float alpha) const {
  Rgb c = colors_->color(id, palette_);
  if (shade && colors_->life(colors_->resolve(id)) == StateLife::kLive) c = shadeByBelief(c, probability);
  return Ogre::ColourValue(c.r, c.g, c.b, alpha);
}

void StatePoseDisplay::noteClock() { colors_->noteClock(ros::Time::now().toSec()); }

void StatePoseDisplay::updateBaseFrame() {
  // States already waiting were relabelled with the old frame.
  if (tf_filter_) tf_filter_->clear();
  if (context_) context_->queueRender();
}

void StatePoseDisplay::updatePalette() {
  palette_ = Palette(static_cast<PaletteId>(palette_property_->getOptionInt()));
  ++palette_changes_;
  if (context_) context_->queueRender();
}

}  // namespace rviz_plugins
}  // namespace topo_em
