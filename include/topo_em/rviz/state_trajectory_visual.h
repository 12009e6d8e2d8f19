// The Ogre side of the state trajectory display: one point cloud, owned here.
#pragma once

#include <memory>
#include <vector>

#include <rviz/ogre_helpers/point_cloud.h>

namespace Ogre {
class SceneManager;
class SceneNode;
}  // namespace Ogre

namespace topo_em {
namespace rviz_plugins {

class StateTrajectoryVisual {
 public:
  enum class Style { kPoints = 0, kSquares = 1, kSpheres = 2 };

  // Draws under `parent_node`, whose frame is the fixed frame.
  StateTrajectoryVisual(Ogre::SceneManager* scene_manager, Ogre::SceneNode* parent_node);
  ~StateTrajectoryVisual();
  StateTrajectoryVisual(const StateTrajectoryVisual&) = delete;
  StateTrajectoryVisual& operator=(const StateTrajectoryVisual&) = delete;

  // `size`: pixels for kPoints, metres for the others (as in rviz's PointCloud display).
  void setStyle(Style style, float size);
  void setAlpha(float alpha);
  // Replaces every drawn point (positions in the fixed frame [m], colours with alpha).
  void setPoints(std::vector<rviz::PointCloud::Point>* points);

 private:
  Ogre::SceneManager* scene_manager_;
  Ogre::SceneNode* node_;
  std::unique_ptr<rviz::PointCloud> cloud_;
};

}  // namespace rviz_plugins
}  // namespace topo_em
