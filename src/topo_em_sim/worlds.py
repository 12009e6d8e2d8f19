"""The two worlds of the simulator: the paper's experiment and a larger office floor.

Walls have a thickness of 0.2 m between a room and a corridor (two faces and a door frame);
the outer faces of the building are single segments, which a ray from inside cannot tell apart.
"""

import numpy as np

from .world import Rect, WorldBuilder, door_visit

WALL = 0.2          # thickness of an inner wall [m]


def paper_world():
    """Vale & Ribeiro's experiment: the robot is driven from a corridor through a 1 m door into
    an 8 m x 8 m room with tables, chairs and people. Labels: corridor, entrance, room.

    As in the paper (section 4) the trip is one way: the robot starts 38 m down a 2 m x 96 m
    corridor, drives east to the door, turns north into the room, and tours the middle of the
    room clockwise, once per loop, cutting the corners as a driver would (stopping to turn on
    the spot makes the 180 deg laser's free area jump as it does in the door). The corridor
    reaches beyond the laser's 30 m both ways from where the robot drives, so that it is what
    the paper describes, "a large free-area measured only by the laser": a short corridor with
    a closed end in view makes the laser's free area a ramp along it instead, and the ramp a
    row of states.
    """
    b = WorldBuilder("paper")
    corridor = Rect(-40.0, -1.0, 56.0, 1.0)
    room = Rect(12.0, 1.0 + WALL, 20.0, 9.0 + WALL)
    b.wall(corridor.x0, -1.0, corridor.x1, -1.0)  # corridor south
    b.wall(corridor.x0, -1.0, corridor.x0, 1.0)   # corridor west end
    b.wall(corridor.x1, -1.0, corridor.x1, 1.0)   # corridor east end
    b.wall(corridor.x0, 1.0, corridor.x1, 1.0)    # corridor north (the room's south wall, outer face)
    b.wall(room.x0, room.y0, room.x1, room.y0)    # room south face of the shared wall
    b.wall(room.x0, 1.0, room.x0, room.y1)        # room west (closes the shared wall's ends)
    b.wall(room.x1, 1.0, room.x1, room.y1)        # room east
    b.wall(room.x0, room.y1, room.x1, room.y1)    # room north
    door = b.door(18.0, 1.0 + 0.5 * WALL, "x", 1.0, WALL, "entrance", radius=1.0)

    # Furniture stands along the walls, as in a meeting room: the robot's tour goes round the
    # open middle, where the sonars hear little within their 5 m and people walk.
    b.table(13.1, 5.6, 0.9, 2.0)                  # long table by the west wall
    for cy in (5.0, 6.2):
        b.box(13.85, cy, 0.45, 0.45)
    b.table(18.6, 8.0, 1.0, 1.0)                  # square table in the north-east corner
    for cx, cy in ((17.6, 8.0), (18.6, 7.05)):
        b.box(cx, cy, 0.45, 0.45)
    b.box(13.4, room.y1 - 0.2, 2.0, 0.4)          # cabinet against the north wall
    b.box(room.x0 + 0.2, 2.6, 0.4, 1.6)           # shelf against the west wall
    b.box(room.x1 - 0.4, 3.0, 0.8, 1.2)           # desk east of the door
    b.box(18.95, 3.0, 0.45, 0.45)                 # its chair

    b.area("room", room)
    b.area("corridor", corridor)
    approach = [(-20.0, 0.0), (door.x, 0.0), (door.x, 2.6)]
    tour = [(17.6, 4.4), (17.1, 3.8), (15.3, 3.8), (14.8, 4.4), (14.8, 6.4), (15.3, 7.0), (17.1, 7.0),
            (17.6, 6.4), (17.6, 4.4)]
    people_areas = [Rect(room.x0 + 0.3, room.y0 + 0.3, room.x1 - 0.3, room.y1 - 0.3)]
    return b.build(tour, start_yaw=0.0, people_areas=people_areas, default_people=3,
                   labels=("corridor", "entrance", "room"), approach=approach)


def _furnish(b, room, door_side):
    """A desk with two chairs against the wall opposite the door and a cabinet in a corner of
    that wall, clear of the 1 m band along the door's wall where the robot enters."""
    x0, y0, x1, y1 = room.x0, room.y0, room.x1, room.y1
    cx, cy = room.center
    if door_side in ("south", "north"):
        back = y1 if door_side == "south" else y0
        s = -1.0 if door_side == "south" else 1.0     # from the back wall into the room
        b.box(cx, back + s * 0.35, 1.4, 0.7)                      # desk
        for dx in (-0.4, 0.4):
            b.box(cx + dx, back + s * 1.0, 0.45, 0.45)            # chairs
        b.box(x0 + 0.3, back + s * 0.5, 0.6, 1.0)                 # cabinet
        b.table(x1 - 0.9, back + s * 1.4, 1.0, 0.7)
    else:
        back = x1 if door_side == "west" else x0
        s = -1.0 if door_side == "west" else 1.0
        b.box(back + s * 0.35, cy, 0.7, 1.4)
        for dy in (-0.4, 0.4):
            b.box(back + s * 1.0, cy + dy, 0.45, 0.45)
        b.box(back + s * 0.5, y0 + 0.3, 1.0, 0.6)
        b.table(back + s * 1.4, y1 - 0.9, 0.7, 1.0)


def office_world():
    """An office floor, 40 m x 26 m: corridor A (east-west, 2 m wide) and corridor B
    (north-south, 2 m wide) in a T, twelve furnished rooms off them, one door each.
    Labels: corridor, room, doorway (the labels of the CARMEN logs).

    The robot starts at the west end of corridor A and visits nine rooms: four off A to the
    west of the junction, three off B, then two off A to the east, and returns along A.
    """
    b = WorldBuilder("office")
    corr_a = Rect(0.0, 0.0, 40.0, 2.0)
    corr_b = Rect(19.0, 2.0, 21.0, 20.0)
    b.wall(0.0, 0.0, 40.0, 0.0)
    b.wall(0.0, 0.0, 0.0, 2.0)
    b.wall(40.0, 0.0, 40.0, 2.0)
    b.wall(0.0, 2.0, 19.0, 2.0)
    b.wall(21.0, 2.0, 40.0, 2.0)
    b.wall(19.0, 2.0, 19.0, 20.0)
    b.wall(21.0, 2.0, 21.0, 20.0)
    b.wall(19.0, 20.0, 21.0, 20.0)
    b.area("corridor", corr_a)
    b.area("corridor", corr_b)

    rooms = {}
    doors = {}

    def add_room(name, rect, door_xy, door_side):
        b.rect_walls(rect)
        b.area("room", rect)
        axis = "x" if door_side in ("south", "north") else "y"
        doors[name] = b.door(door_xy[0], door_xy[1], axis, 0.9, WALL, "doorway", radius=0.75)
        rooms[name] = rect
        _furnish(b, rect, door_side)

    s_y0, s_y1 = -6.0, -WALL                      # rooms south of A; door on their north wall
    add_room("r1", Rect(0.0, s_y0, 8.0, s_y1), (6.0, -0.5 * WALL), "north")
    add_room("r2", Rect(8.0 + WALL, s_y0, 16.0, s_y1), (10.0, -0.5 * WALL), "north")
    add_room("r3", Rect(24.0, s_y0, 32.0, s_y1), (26.0, -0.5 * WALL), "north")
    add_room("r4", Rect(32.0 + WALL, s_y0, 40.0, s_y1), (36.0, -0.5 * WALL), "north")
    n_y0, n_y1 = 2.0 + WALL, 8.0                  # rooms north of A; door on their south wall
    dy = 2.0 + 0.5 * WALL
    add_room("r5", Rect(0.0, n_y0, 9.0, n_y1), (4.0, dy), "south")
    add_room("r6", Rect(9.0 + WALL, n_y0, 19.0 - WALL, n_y1), (14.0, dy), "south")
    add_room("r7", Rect(21.0 + WALL, n_y0, 30.0, n_y1), (25.0, dy), "south")
    add_room("r8", Rect(30.0 + WALL, n_y0, 40.0, n_y1), (35.0, dy), "south")
    wx = 19.0 - 0.5 * WALL                        # rooms west of B; door on their east wall
    ex = 21.0 + 0.5 * WALL                        # rooms east of B; door on their west wall
    add_room("r9", Rect(13.0, 8.0 + WALL, 19.0 - WALL, 14.0), (wx, 11.0), "east")
    add_room("r10", Rect(13.0, 14.0 + WALL, 19.0 - WALL, 20.0), (wx, 17.0), "east")
    add_room("r11", Rect(21.0 + WALL, 8.0 + WALL, 27.0, 14.0), (ex, 11.0), "west")
    add_room("r12", Rect(21.0 + WALL, 14.0 + WALL, 27.0, 20.0), (ex, 17.0), "west")

    def visit(name, outside):
        return door_visit(doors[name], rooms[name], outside)

    route = [np.array([1.0, 1.0])]
    route += visit("r5", (4.0, 1.0))
    route += visit("r1", (6.0, 1.0))
    route += visit("r2", (10.0, 1.0))
    route += visit("r6", (14.0, 1.0))
    route += [np.array([20.0, 1.0])]
    route += visit("r9", (20.0, 11.0))
    route += visit("r11", (20.0, 11.0))
    route += visit("r12", (20.0, 17.0))
    route += [np.array([20.0, 1.0])]
    route += visit("r8", (35.0, 1.0))
    route += visit("r4", (36.0, 1.0))
    route += [np.array([39.0, 1.0]), np.array([1.0, 1.0])]
    people_areas = [Rect(r.x0 + 0.3, r.y0 + 0.3, r.x1 - 0.3, r.y1 - 0.3) for r in rooms.values()]
    return b.build(np.array(route), start_yaw=0.0, people_areas=people_areas, default_people=6,
                   labels=("corridor", "doorway", "room"))


WORLDS = {"paper": paper_world, "office": office_world}


def make_world(name):
    """The world called `name` ("paper" or "office"); KeyError for anything else."""
    return WORLDS[name]()


__all__ = ["WORLDS", "make_world", "paper_world", "office_world"]
