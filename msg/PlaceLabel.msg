# Ground-truth place label (simulator, or a labelled log converted by the CARMEN importer).
std_msgs/Header header   # stamp: time the robot was at this place; frame_id: robot base frame
string label             # place name, e.g. "corridor", "entrance", "room", "doorway"
