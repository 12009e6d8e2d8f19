#include "topo_em/ros/params.h"

#include <utility>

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

bool toDouble(const XmlRpc::XmlRpcValue& v, double* out) {
  if (v.getType() == XmlRpc::XmlRpcValue::TypeDouble) *out = static_cast<const double&>(v);
  else if (v.getType() == XmlRpc::XmlRpcValue::TypeInt) *out = static_cast<const int&>(v);
  else return false;
  return true;
}

// An unset member (v null) keeps *value; one `as` cannot convert is false, *value untouched.
template <class T, class As>
bool read(const XmlRpc::XmlRpcValue* v, As as, T* value) {
  if (!v) return true;
  T out;
  if (!as(*v, &out)) return false;
  *value = std::move(out);
  return true;
}

}  // namespace

RosParamSource::RosParamSource(const ros::NodeHandle& nh) : nh_(nh), where_(nh.getNamespace()), top_(true) {
  // One call for the whole namespace; an unset namespace reads as an empty dictionary.
  if (!nh_.getParam(nh_.getNamespace(), value_) || value_.getType() != XmlRpc::XmlRpcValue::TypeStruct)
    value_ = XmlRpc::XmlRpcValue();
}

RosParamSource::RosParamSource(const ros::NodeHandle& nh, XmlRpc::XmlRpcValue value, std::string where, bool top)
    : nh_(nh), value_(std::move(value)), where_(std::move(where)), top_(top) {}

std::string RosParamSource::name(const std::string& key) const {
  return top_ ? nh_.resolveName(key) : where_ + "." + key;
}

const XmlRpc::XmlRpcValue* RosParamSource::find(const std::string& key) const {
  return isDict() && value_.hasMember(key) ? &value_[key] : nullptr;
}

bool RosParamSource::wrongType(const std::string& key, const char* expected, std::string* error) const {
  return param_tables::fail("parameter " + name(key) + " must be a " + expected + ", got a " +
                                typeName(find(key)->getType()),
                            error);
}

bool RosParamSource::get(const std::string& key, double* value, std::string* error) const {
  return read(find(key), toDouble, value) || wrongType(key, "number", error);
}

bool RosParamSource::get(const std::string& key, int* value, std::string* error) const {
  const auto as = [](const XmlRpc::XmlRpcValue& v, int* out) {
    if (v.getType() != XmlRpc::XmlRpcValue::TypeInt) return false;
    *out = static_cast<const int&>(v);
    return true;
  };
  return read(find(key), as, value) || wrongType(key, "int", error);
}

bool RosParamSource::get(const std::string& key, bool* value, std::string* error) const {
  const auto as = [](const XmlRpc::XmlRpcValue& v, bool* out) {
    if (v.getType() != XmlRpc::XmlRpcValue::TypeBoolean) return false;
    *out = static_cast<const bool&>(v);
    return true;
  };
  return read(find(key), as, value) || wrongType(key, "bool", error);
}

bool RosParamSource::get(const std::string& key, std::string* value, std::string* error) const {
  const auto as = [](const XmlRpc::XmlRpcValue& v, std::string* out) {
    if (v.getType() != XmlRpc::XmlRpcValue::TypeString) return false;
    *out = static_cast<const std::string&>(v);
    return true;
  };
  return read(find(key), as, value) || wrongType(key, "string", error);
}

bool RosParamSource::get(const std::string& key, std::vector<double>* value, std::string* error) const {
  const auto as = [](const XmlRpc::XmlRpcValue& v, std::vector<double>* out) {
    if (v.getType() != XmlRpc::XmlRpcValue::TypeArray) return false;
    out->resize(static_cast<std::size_t>(v.size()));
    for (int k = 0; k < v.size(); ++k)
      if (!toDouble(v[k], &(*out)[static_cast<std::size_t>(k)])) return false;
    return true;
  };
  return read(find(key), as, value) || wrongType(key, "list of numbers", error);
}

bool RosParamSource::get(const std::string& key, std::vector<std::string>* value, std::string* error) const {
  const auto as = [](const XmlRpc::XmlRpcValue& v, std::vector<std::string>* out) {
    if (v.getType() != XmlRpc::XmlRpcValue::TypeArray) return false;
    for (int k = 0; k < v.size(); ++k) {
      if (v[k].getType() != XmlRpc::XmlRpcValue::TypeString) return false;
      out->push_back(static_cast<const std::string&>(v[k]));
    }
    return true;
  };
  return read(find(key), as, value) || wrongType(key, "list of strings", error);
}

bool RosParamSource::has(const std::string& key) const { return find(key) != nullptr; }

RosParamSource RosParamSource::member(const std::string& key) const {
  const XmlRpc::XmlRpcValue* v = find(key);
  return RosParamSource(nh_, v ? *v : XmlRpc::XmlRpcValue(), name(key), false);
}

std::size_t RosParamSource::size() const {
  return value_.getType() == XmlRpc::XmlRpcValue::TypeArray ? static_cast<std::size_t>(value_.size()) : 0;
}

RosParamSource RosParamSource::element(std::size_t k) const {
  return RosParamSource(nh_, value_[static_cast<int>(k)], where_ + "[" + std::to_string(k) + "]", false);
}

bool RosParamSource::lookup(const std::string& key, const std::string& param, RosParamSource* out,
                            std::string* error) const {
  XmlRpc::XmlRpcValue v;
  if (!nh_.getParam(param, v))
    return param_tables::fail(name(key) + " names " + nh_.resolveName(param) + ", which is not set", error);
  *out = RosParamSource(nh_, v, nh_.resolveName(param), false);
  return true;
}

}  // namespace topo_em
