// The ROS parameter server as a source of param_tables.h: the nodelets read their
// parameters with readParams(RosParamSource(pnh), &params, &error), which returns false with a
// message naming the parameter, so a nodelet refuses to start on bad configuration. The keys,
// types, defaults and checks are param_tables.h's, shared with the offline tool.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include <XmlRpcValue.h>
#include <ros/node_handle.h>

#include "topo_em/param_tables.h"

namespace topo_em {

/// The parameters under a NodeHandle's namespace (fetched once, at construction), or a value
/// nested in them. Typed as XmlRpc types them (rosparam load: PyYAML's YAML 1.1 typing).
class RosParamSource {
 public:
  RosParamSource() = default;
  explicit RosParamSource(const ros::NodeHandle& nh);

  bool get(const std::string& key, double* value, std::string* error) const;
  bool get(const std::string& key, int* value, std::string* error) const;
  bool get(const std::string& key, bool* value, std::string* error) const;
  bool get(const std::string& key, std::string* value, std::string* error) const;
  bool get(const std::string& key, std::vector<double>* value, std::string* error) const;
  bool get(const std::string& key, std::vector<std::string>* value, std::string* error) const;

  bool has(const std::string& key) const;
  RosParamSource member(const std::string& key) const;
  std::size_t size() const;
  RosParamSource element(std::size_t k) const;
  bool isDict() const { return value_.getType() == XmlRpc::XmlRpcValue::TypeStruct; }
  const std::string& where() const { return where_; }
  /// `param` resolved against the NodeHandle's namespace (~name, relative or absolute).
  bool lookup(const std::string& key, const std::string& param, RosParamSource* out, std::string* error) const;

 private:
  RosParamSource(const ros::NodeHandle& nh, XmlRpc::XmlRpcValue value, std::string where, bool top);
  std::string name(const std::string& key) const;  ///< a member's name in messages
  /// The member `key`, or nullptr when not set.
  const XmlRpc::XmlRpcValue* find(const std::string& key) const;
  bool wrongType(const std::string& key, const char* expected, std::string* error) const;

  ros::NodeHandle nh_;
  XmlRpc::XmlRpcValue value_;
  std::string where_;
  bool top_ = false;  ///< the namespace itself: members are named nh.resolveName(key)
};

}  // namespace topo_em
