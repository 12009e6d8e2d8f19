#include "topo_em/ros/params.h"

#include <cmath>

#include <XmlRpcValue.h>

namespace topo_em {

namespace {

const char* typeName(XmlRpc::XmlRpcValue::Type t) {
  switch (t) {
    case XmlRpc::XmlRpcValue::TypeBoolean: return "bool";
    case XmlRpc::XmlRpcValue::TypeInt: return "int";
    case XmlRpc::XmlRpcValue::TypeDouble: return "double";
    case XmlRpc::XmlRpcValue::TypeString: return "string";
    case XmlRpc::XmlRpcValue::TypeArray: return "list";
    case XmlRpc::XmlRpcValue::TypeStruct: return "dictionary";
    default: return "unknown";
  }
}

bool wrongType(const ros::NodeHandle& nh, const std::string& name, const char* expected,
               const XmlRpc::XmlRpcValue& v, std::string* error) {
  if (error)
    *error = "parameter " + nh.resolveName(name) + " must be a " + expected + ", got a " + typeName(v.getType());
  return false;
}

bool toDouble(XmlRpc::XmlRpcValue& v, double* out) {
  if (v.getType() == XmlRpc::XmlRpcValue::TypeDouble) {
    *out = static_cast<double>(v);
    return true;
  }
  if (v.getType() == XmlRpc::XmlRpcValue::TypeInt) {
    *out = static_cast<int>(v);
    return true;
  }
  return false;
}

bool validated(const ros::NodeHandle& nh, const std::string& problem, std::string* error) {
  if (problem.empty()) return true;
  if (error) *error = "parameters under " + nh.getNamespace() + ": " + problem;
  return false;
}

}  // namespace

bool readParam(const ros::NodeHandle& nh, const std::string& name, double* value, std::string* error) {
  XmlRpc::XmlRpcValue v;
  if (!nh.getParam(name, v)) return true;
  return toDouble(v, value) || wrongType(nh, name, "number", v, error);
}

bool readParam(const ros::NodeHandle& nh, const std::string& name, int* value, std::string* error) {
  XmlRpc::XmlRpcValue v;
  if (!nh.getParam(name, v)) return true;
  if (v.getType() != XmlRpc::XmlRpcValue::TypeInt) return wrongType(nh, name, "int", v, error);
  *value = static_cast<int>(v);
  return true;
}

bool readParam(const ros::NodeHandle& nh, const std::string& name, bool* value, std::string* error) {
  XmlRpc::XmlRpcValue v;
  if (!nh.getParam(name, v)) return true;
  if (v.getType() != XmlRpc::XmlRpcValue::TypeBoolean) return wrongType(nh, name, "bool", v, error);
  *value = static_cast<bool>(v);
  return true;
}

bool readParam(const ros::NodeHandle& nh, const std::string& name, std::string* value, std::string* error) {
  XmlRpc::XmlRpcValue v;
  if (!nh.getParam(name, v)) return true;
  if (v.getType() != XmlRpc::XmlRpcValue::TypeString) return wrongType(nh, name, "string", v, error);
  *value = static_cast<std::string>(v);
  return true;
}

bool readParam(const ros::NodeHandle& nh, const std::string& name, std::vector<double>* value, std::string* error) {
  XmlRpc::XmlRpcValue v;
  if (!nh.getParam(name, v)) return true;
  if (v.getType() != XmlRpc::XmlRpcValue::TypeArray) return wrongType(nh, name, "list of numbers", v, error);
  std::vector<double> out(static_cast<std::size_t>(v.size()));
  for (int k = 0; k < v.size(); ++k)
    if (!toDouble(v[k], &out[static_cast<std::size_t>(k)])) return wrongType(nh, name, "list of numbers", v, error);
  *value = std::move(out);
  return true;
}

bool readParam(const ros::NodeHandle& nh, const std::string& name, std::vector<std::string>* value,
               std::string* error) {
  XmlRpc::XmlRpcValue v;
  if (!nh.getParam(name, v)) return true;
  if (v.getType() != XmlRpc::XmlRpcValue::TypeArray) return wrongType(nh, name, "list of strings", v, error);
  std::vector<std::string> out;
  for (int k = 0; k < v.size(); ++k) {
    if (v[k].getType() != XmlRpc::XmlRpcValue::TypeString) return wrongType(nh, name, "list of strings", v, error);
    out.push_back(static_cast<std::string>(v[k]));
  }
  *value = std::move(out);
  return true;
}

bool readParams(const ros::NodeHandle& nh, core::HmmParams* p, std::string* error) {
  return readParam(nh, "default_self_transition", &p->default_self_transition, error) &&
         readParam(nh, "transition_floor", &p->transition_floor, error) &&
         readParam(nh, "new_state_prior", &p->new_state_prior, error) &&
         readParam(nh, "max_log_emission_ratio", &p->max_log_emission_ratio, error) &&
         readParam(nh, "initial_belief_from_weights", &p->initial_belief_from_weights, error) &&
         validated(nh, p->validate(), error);
}

bool readParams(const ros::NodeHandle& nh, core::DynamicEmParams* p, std::string* error) {
  std::string entropy_mode = core::toString(p->entropy_mode);
  std::string new_state_init = core::toString(p->new_state_init);
  int store_capacity = static_cast<int>(p->store_capacity);
  int min_observations = static_cast<int>(p->min_observations);
  int seed = static_cast<int>(p->seed);
  std::vector<double> resolution(p->em.feature_resolution.data(),
                                 p->em.feature_resolution.data() + p->em.feature_resolution.size());
  if (!(readParam(nh, "initial_states", &p->initial_states, error) &&
        readParam(nh, "max_states", &p->max_states, error) &&
        readParam(nh, "entropy_mode", &entropy_mode, error) &&
        readParam(nh, "entropy_threshold", &p->entropy_threshold, error) &&
        readParam(nh, "new_state_init", &new_state_init, error) &&
        readParam(nh, "penalty_factor", &p->penalty_factor, error) &&
        readParam(nh, "oscillation_interval", &p->oscillation_interval, error) &&
        readParam(nh, "oscillation_threshold", &p->oscillation_threshold, error) &&
        readParam(nh, "max_outer_steps", &p->max_outer_steps, error) &&
        readParam(nh, "search_period", &p->search_period, error) &&
        readParam(nh, "search_fraction", &p->search_fraction, error) &&
        readParam(nh, "novelty_observations", &p->novelty_observations, error) &&
        readParam(nh, "store_capacity", &store_capacity, error) &&
        readParam(nh, "min_observations", &min_observations, error) &&
        readParam(nh, "seed", &seed, error) &&
        readParam(nh, "em_max_iterations", &p->em.max_iterations, error) &&
        readParam(nh, "em_stability_window", &p->em.stability_window, error) &&
        readParam(nh, "em_delta_threshold", &p->em.delta_threshold, error) &&
        readParam(nh, "em_feature_resolution", &resolution, error) &&
        readParam(nh, "em_resolution_fraction", &p->em.resolution_fraction, error)))
    return false;
  if (entropy_mode == core::toString(core::EntropyMode::Normalized)) p->entropy_mode = core::EntropyMode::Normalized;
  else if (entropy_mode == core::toString(core::EntropyMode::Paper)) p->entropy_mode = core::EntropyMode::Paper;
  else return validated(nh, "entropy_mode must be \"normalized\" or \"paper\", not \"" + entropy_mode + "\"", error);
  bool init_known = false;
  for (core::NewStateInit init : {core::NewStateInit::Combination, core::NewStateInit::Uniform,
                                  core::NewStateInit::PoorlyRepresented})
    if (new_state_init == core::toString(init)) {
      p->new_state_init = init;
      init_known = true;
    }
  if (!init_known)
    return validated(nh, "new_state_init must be \"combination\", \"uniform\" or \"poorly_represented\", not \"" +
                             new_state_init + "\"", error);
  if (store_capacity < 1 || min_observations < 0 || seed < 0)
    return validated(nh, "store_capacity must be >= 1, min_observations and seed >= 0", error);
  p->store_capacity = static_cast<std::size_t>(store_capacity);
  p->min_observations = static_cast<std::size_t>(min_observations);
  p->seed = static_cast<std::uint64_t>(seed);
  p->em.feature_resolution = Eigen::Map<const Eigen::VectorXd>(resolution.data(), static_cast<Eigen::Index>(resolution.size()));
  return validated(nh, p->em.validate(), error);
}

const char* toString(SensorInput::Type type) {
  switch (type) {
    case SensorInput::kLaserScan: return "laser";
    case SensorInput::kSonarRange: return "sonar_range";
    case SensorInput::kSonarPointCloud: return "sonar_pointcloud";
    case SensorInput::kSonarPointCloud2: return "sonar_pointcloud2";
  }
  return "?";
}

namespace {

// Members of an XmlRpc struct, with the same wrong-type reporting as readParam.
bool member(XmlRpc::XmlRpcValue& v, const std::string& key, double* out, const std::string& where, std::string* error) {
  if (!v.hasMember(key)) return true;
  if (toDouble(v[key], out)) return true;
  if (error) *error = where + "." + key + " must be a number";
  return false;
}

bool member(XmlRpc::XmlRpcValue& v, const std::string& key, std::string* out, const std::string& where,
            std::string* error) {
  if (!v.hasMember(key)) return true;
  if (v[key].getType() == XmlRpc::XmlRpcValue::TypeString) {
    *out = static_cast<std::string>(v[key]);
    return true;
  }
  if (error) *error = where + "." + key + " must be a string";
  return false;
}

bool member(XmlRpc::XmlRpcValue& v, const std::string& key, int* out, const std::string& where, std::string* error) {
  if (!v.hasMember(key)) return true;
  if (v[key].getType() == XmlRpc::XmlRpcValue::TypeInt) {
    *out = static_cast<int>(v[key]);
    return true;
  }
  if (error) *error = where + "." + key + " must be an int";
  return false;
}

bool readTransducers(XmlRpc::XmlRpcValue& list, const std::string& where, SensorInput* input, std::string* error) {
  if (list.getType() != XmlRpc::XmlRpcValue::TypeArray || list.size() == 0) {
    if (error) *error = where + " must be a non-empty list of {frame, x, y, yaw, cone_angle, min_range, max_range}";
    return false;
  }
  for (int t = 0; t < list.size(); ++t) {
    const std::string w = where + "[" + std::to_string(t) + "]";
    if (list[t].getType() != XmlRpc::XmlRpcValue::TypeStruct) {
      if (error) *error = w + " must be a dictionary";
      return false;
    }
    core::SonarTransducer tr;
    tr.aperture = 0.5236;  // 30 degrees: Polaroid 6500 series
    tr.max_range = 5.0;
    std::string frame = "sonar_" + std::to_string(t);
    if (!(member(list[t], "frame", &frame, w, error) && member(list[t], "x", &tr.x, w, error) &&
          member(list[t], "y", &tr.y, w, error) && member(list[t], "yaw", &tr.yaw, w, error) &&
          member(list[t], "cone_angle", &tr.aperture, w, error) && member(list[t], "min_range", &tr.min_range, w, error) &&
          member(list[t], "max_range", &tr.max_range, w, error)))
      return false;
    input->sonar.transducers.push_back(tr);
    input->transducer_frames.push_back(frame);
  }
  return true;
}

}  // namespace

bool readParams(const ros::NodeHandle& nh, FeaturesConfig* config, std::string* error) {
  XmlRpc::XmlRpcValue sensors;
  if (!nh.getParam("sensors", sensors) || sensors.getType() != XmlRpc::XmlRpcValue::TypeArray || sensors.size() == 0) {
    if (error)
      *error = "parameter " + nh.resolveName("sensors") +
               " must be a non-empty list of sensors {name, type, topic, ...} (see launch/config/features.yaml)";
    return false;
  }
  core::FeatureExtractor::Params& ex = config->extractor;
  ex.sensors.clear();
  config->inputs.clear();
  for (int k = 0; k < sensors.size(); ++k) {
    const std::string where = nh.resolveName("sensors") + "[" + std::to_string(k) + "]";
    XmlRpc::XmlRpcValue& v = sensors[k];
    if (v.getType() != XmlRpc::XmlRpcValue::TypeStruct) {
      if (error) *error = where + " must be a dictionary";
      return false;
    }
    SensorInput in;
    core::SensorConfig sc;
    std::string type = "laser";
    double field_of_view = M_PI;
    sc.max_range = 80.0;  // SICK LMS 2xx
    if (!(member(v, "name", &in.name, where, error) && member(v, "type", &type, where, error) &&
          member(v, "topic", &in.topic, where, error) && member(v, "timeout", &sc.timeout, where, error)))
      return false;
    if (in.name.empty()) {
      if (error) *error = where + ".name must be set";
      return false;
    }
    if (in.topic.empty()) in.topic = in.name;
    if (type == "laser") {
      in.type = SensorInput::kLaserScan;
      in.kind = core::SensorKind::kLaser;
      if (!(member(v, "max_range", &sc.max_range, where, error) &&
            member(v, "field_of_view", &field_of_view, where, error) &&
            member(v, "min_valid_beams", &in.laser.min_valid_beams, where, error) &&
            member(v, "min_valid_fraction", &in.laser.min_valid_fraction, where, error)))
        return false;
      in.laser.max_range = sc.max_range;
      if (v.hasMember("nan_is_no_return")) {
        if (v["nan_is_no_return"].getType() != XmlRpc::XmlRpcValue::TypeBoolean) {
          if (error) *error = where + ".nan_is_no_return must be a bool";
          return false;
        }
        in.laser.nan_is_no_return = static_cast<bool>(v["nan_is_no_return"]);
      }
      sc.max_area = core::laserMaxFreeArea(field_of_view, sc.max_range);
      const std::string problem = in.laser.validate();
      if (!problem.empty()) {
        if (error) *error = where + ": " + problem;
        return false;
      }
    } else if (type == "sonar_range" || type == "sonar_pointcloud" || type == "sonar_pointcloud2") {
      in.type = type == "sonar_range" ? SensorInput::kSonarRange
                : type == "sonar_pointcloud" ? SensorInput::kSonarPointCloud : SensorInput::kSonarPointCloud2;
      in.kind = core::SensorKind::kSonar;
      std::string transducers_param;
      if (!member(v, "transducers_param", &transducers_param, where, error)) return false;
      XmlRpc::XmlRpcValue list;
      if (!transducers_param.empty()) {
        if (!nh.getParam(transducers_param, list)) {
          if (error) *error = where + ".transducers_param names " + nh.resolveName(transducers_param) + ", which is not set";
          return false;
        }
      } else if (v.hasMember("transducers")) {
        list = v["transducers"];
      } else {
        if (error) *error = where + " needs transducers (a list) or transducers_param (a parameter holding one)";
        return false;
      }
      if (!readTransducers(list, where + ".transducers", &in, error)) return false;
      const std::string problem = in.sonar.validate();
      if (!problem.empty()) {
        if (error) *error = where + ": " + problem;
        return false;
      }
      const core::SonarFreeAreaCalculator calc(in.sonar);
      sc.max_range = calc.maxRange();
      sc.max_area = calc.maxArea();
    } else {
      if (error)
        *error = where + ".type must be laser, sonar_range, sonar_pointcloud or sonar_pointcloud2, not \"" + type + "\"";
      return false;
    }
    sc.name = in.name;
    sc.kind = in.kind;
    ex.sensors.push_back(sc);
    config->inputs.push_back(in);
  }
  if (!(readParam(nh, "features", &ex.features, error) && readParam(nh, "window", &ex.window, error) &&
        readParam(nh, "min_count", &ex.min_count, error) &&
        readParam(nh, "time_reset_threshold", &ex.time_reset_threshold, error) &&
        readParam(nh, "base_frame", &config->base_frame, error) &&
        readParam(nh, "publish_on", &config->publish_on, error) &&
        readParam(nh, "publish_rate", &config->publish_rate, error) &&
        readParam(nh, "min_publish_interval", &config->min_publish_interval, error)))
    return false;
  if (config->publish_on.empty()) config->publish_on = config->inputs.front().name;
  bool known = false;
  for (const SensorInput& in : config->inputs) known = known || in.name == config->publish_on;
  if (!known) return validated(nh, "publish_on names no configured sensor: " + config->publish_on, error);
  if (!(config->publish_rate >= 0.0)) return validated(nh, "publish_rate must be >= 0", error);
  if (!(config->min_publish_interval >= 0.0) || !std::isfinite(config->min_publish_interval))
    return validated(nh, "min_publish_interval must be finite and >= 0", error);
  return validated(nh, ex.validate(), error);
}

bool readParams(const ros::NodeHandle& nh, core::TransitionParams* p, std::string* error) {
  return readParam(nh, "dirichlet_alpha", &p->dirichlet_alpha, error) && validated(nh, p->validate(), error);
}

}  // namespace topo_em
