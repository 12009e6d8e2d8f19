#include "topo_em/rviz/state_trajectory_visual.h"

#include <OgreSceneManager.h>
#include <OgreSceneNode.h>

namespace topo_em {
namespace rviz_plugins {

StateTrajectoryVisual::StateTrajectoryVisual(Ogre::SceneManager* scene_manager, Ogre::SceneNode* parent_node)
    : scene_manager_(scene_manager), node_(parent_node->createChildSceneNode()), cloud_(new rviz::PointCloud()) {
  node_->attachObject(cloud_.get());
}

StateTrajectoryVisual::~StateTrajectoryVisual() {
  node_->detachAllObjects();
  cloud_.reset();
  scene_manager_->destroySceneNode(node_);
}

void StateTrajectoryVisual::setStyle(Style style, float size) {
  switch (style) {
    case Style::kPoints:
      cloud_->setRenderMode(rviz::PointCloud::RM_POINTS);
      break;
    case Style::kSquares:
      cloud_->setRenderMode(rviz::PointCloud::RM_SQUARES);
      break;
    case Style::kSpheres:
      cloud_->setRenderMode(rviz::PointCloud::RM_SPHERES);
      break;
  }
  cloud_->setDimensions(size, size, size);
}

void StateTrajectoryVisual::setAlpha(float alpha) { cloud_->setAlpha(alpha); }

void StateTrajectoryVisual::setPoints(std::vector<rviz::PointCloud::Point>* points) {
  cloud_->clear();
  if (!points->empty()) cloud_->addPoints(points->data(), static_cast<std::uint32_t>(points->size()));
}

}  // namespace rviz_plugins
}  // namespace topo_em
