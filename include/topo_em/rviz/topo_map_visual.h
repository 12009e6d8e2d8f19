// The Ogre side of the topological map display: a sphere and a label per state, an arrow per
// drawn transition, a halo around the current state. Objects are kept across updates and
// changed in place; only states and transitions that come or go create or destroy objects.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <OgreColourValue.h>
#include <rviz/ogre_helpers/ogre_vector.h>

namespace Ogre {
class SceneManager;
class SceneNode;
}  // namespace Ogre

namespace rviz {
class Arrow;
class MovableText;
class Shape;
}  // namespace rviz

namespace topo_em {
namespace rviz_plugins {

struct NodeView {
  std::uint32_t id = 0;
  Ogre::Vector3 position = Ogre::Vector3::ZERO;  // fixed frame [m]
  Ogre::ColourValue color;
  std::string label;
  bool current = false;  // the most likely state now
  float alpha = 1.0f;    // multiplies GraphStyle::alpha (a node without a pose yet is translucent)
};

struct EdgeView {
  std::uint32_t from = 0;
  std::uint32_t to = 0;
  Ogre::Vector3 start = Ogre::Vector3::ZERO;  // fixed frame [m]
  Ogre::Vector3 end = Ogre::Vector3::ZERO;    // arrow tip [m]
  float width = 0.05f;                        // shaft diameter [m]
  Ogre::ColourValue color;
};

struct GraphStyle {
  float node_size = 0.4f;   // sphere diameter [m]
  float label_size = 0.2f;  // character height [m]
  float alpha = 1.0f;       // [0, 1]
  bool show_labels = true;
};

class TopoMapVisual {
 public:
  TopoMapVisual(Ogre::SceneManager* scene_manager, Ogre::SceneNode* parent_node);
  ~TopoMapVisual();
  TopoMapVisual(const TopoMapVisual&) = delete;
  TopoMapVisual& operator=(const TopoMapVisual&) = delete;

  // Shows exactly these nodes and edges.
  void update(const std::vector<NodeView>& nodes, const std::vector<EdgeView>& edges, const GraphStyle& style);
  void clear();

 private:
  struct Node {
    std::unique_ptr<rviz::Shape> sphere;
    std::unique_ptr<rviz::Shape> halo;
    Ogre::SceneNode* label_node = nullptr;
    std::unique_ptr<rviz::MovableText> label;
  };
  void destroyNode(Node* node);

  Ogre::SceneManager* scene_manager_;
  Ogre::SceneNode* root_;
  std::map<std::uint32_t, Node> nodes_;
  std::map<std::pair<std::uint32_t, std::uint32_t>, std::unique_ptr<rviz::Arrow>> edges_;
};

}  // namespace rviz_plugins
}  // namespace topo_em
