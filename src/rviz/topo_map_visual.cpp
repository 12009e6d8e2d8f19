#include "topo_em/rviz/topo_map_visual.h"

#include <algorithm>
#include <set>

#include <OgreSceneManager.h>
#include <OgreSceneNode.h>
#include <rviz/ogre_helpers/arrow.h>
#include <rviz/ogre_helpers/movable_text.h>
#include <rviz/ogre_helpers/shape.h>

namespace topo_em {
namespace rviz_plugins {
namespace {

constexpr float kHaloScale = 1.8f;   // halo diameter / node diameter
constexpr float kHaloAlpha = 0.35f;  // halo opacity relative to the nodes'

}  // namespace

TopoMapVisual::TopoMapVisual(Ogre::SceneManager* scene_manager, Ogre::SceneNode* parent_node)
    : scene_manager_(scene_manager), root_(parent_node->createChildSceneNode()) {}

TopoMapVisual::~TopoMapVisual() {
  clear();
  scene_manager_->destroySceneNode(root_);
}

void TopoMapVisual::destroyNode(Node* node) {
  node->label.reset();  // detaches itself from label_node
  if (node->label_node) scene_manager_->destroySceneNode(node->label_node);
  node->label_node = nullptr;
  node->halo.reset();
  node->sphere.reset();
}

void TopoMapVisual::clear() {
  for (auto& entry : nodes_) destroyNode(&entry.second);
  nodes_.clear();
  edges_.clear();
}

void TopoMapVisual::update(const std::vector<NodeView>& nodes, const std::vector<EdgeView>& edges,
                           const GraphStyle& style) {
  std::set<std::uint32_t> node_ids;
  for (const NodeView& view : nodes) {
    node_ids.insert(view.id);
    Node& node = nodes_[view.id];
    if (!node.sphere) node.sphere.reset(new rviz::Shape(rviz::Shape::Sphere, scene_manager_, root_));
    node.sphere->setPosition(view.position);
    node.sphere->setScale(Ogre::Vector3(style.node_size));
    node.sphere->setColor(view.color.r, view.color.g, view.color.b, style.alpha * view.alpha);

    if (view.current) {
      if (!node.halo) node.halo.reset(new rviz::Shape(rviz::Shape::Sphere, scene_manager_, root_));
      node.halo->setPosition(view.position);
      node.halo->setScale(Ogre::Vector3(style.node_size * kHaloScale));
      node.halo->setColor(view.color.r, view.color.g, view.color.b, style.alpha * kHaloAlpha);
    } else {
      node.halo.reset();
    }

    if (!node.label) {
      node.label_node = root_->createChildSceneNode();
      node.label.reset(new rviz::MovableText(view.label, "Liberation Sans", style.label_size));
      node.label->setTextAlignment(rviz::MovableText::H_CENTER, rviz::MovableText::V_ABOVE);
      node.label_node->attachObject(node.label.get());
    }
    if (node.label->getCaption() != view.label) node.label->setCaption(view.label);
    if (node.label->getCharacterHeight() != style.label_size) node.label->setCharacterHeight(style.label_size);
    node.label->setColor(Ogre::ColourValue(1.0f, 1.0f, 1.0f, style.alpha));
    node.label_node->setPosition(view.position + Ogre::Vector3(0.0f, 0.0f, 0.5f * kHaloScale * style.node_size));
    node.label_node->setVisible(style.show_labels);
  }
  for (auto it = nodes_.begin(); it != nodes_.end();) {
    if (node_ids.count(it->first) == 0) {
      destroyNode(&it->second);
      it = nodes_.erase(it);
    } else {
      ++it;
    }
  }

  std::set<std::pair<std::uint32_t, std::uint32_t>> edge_keys;
  for (const EdgeView& view : edges) {
    const Ogre::Vector3 direction = view.end - view.start;
    const float length = direction.length();
    if (!(length > 0.0f)) continue;
    const auto key = std::make_pair(view.from, view.to);
    edge_keys.insert(key);
    std::unique_ptr<rviz::Arrow>& arrow = edges_[key];
    if (!arrow) arrow.reset(new rviz::Arrow(scene_manager_, root_));
    const float head_diameter = 2.5f * view.width;
    const float head_length = std::min(0.4f * length, std::max(2.0f * head_diameter, 0.1f));
    arrow->set(length - head_length, view.width, head_length, head_diameter);
    arrow->setPosition(view.start);
    arrow->setDirection(direction);
    arrow->setColor(view.color.r, view.color.g, view.color.b, style.alpha);
  }
  for (auto it = edges_.begin(); it != edges_.end();) {
    if (edge_keys.count(it->first) == 0)
      it = edges_.erase(it);
    else
      ++it;
  }
}

}  // namespace rviz_plugins
}  // namespace topo_em
