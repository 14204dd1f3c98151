"""Dumps what commonroad-io (CommonRoad's own reader, from PyPI) reads from a CommonRoad XML
scenario, as JSON on stdout, for rulesim's importer cross-check (tests/tests/commonroad.rs).

usage: python commonroad_dump.py SCENARIO.xml

Per lanelet: its id, its centre line (commonroad-io's `center_vertices`), the width at each
centre vertex (its distance to the left bound plus its distance to the right bound, measured by
shapely on commonroad-io's bound polylines), its successors, predecessors, left and right
neighbours with their driving direction, its lanelet types, and its speed limit from
commonroad-io's `TrafficSignInterpreter` (None where none, or where the sign's value is not a
number commonroad-io reads). Per dynamic obstacle: its id, type, shape length and width (a
circle's diameter; a polygon's bounding box), and per time step of its initial state and
trajectory the position (the centre of a shape position), orientation, velocity and
acceleration (an interval's midpoint where the file gives an interval; None where absent)."""

import json
import math
import sys

from shapely.geometry import LineString, Point

from commonroad.common.file_reader import CommonRoadFileReader
from commonroad.common.util import Interval
from commonroad.geometry.shape import Circle, Polygon, Rectangle, ShapeGroup
from commonroad.scenario.obstacle import DynamicObstacle
from commonroad.scenario.traffic_sign import SupportedTrafficSignCountry
from commonroad.scenario.traffic_sign_interpreter import TrafficSignInterpreter


def num(v):
    if v is None:
        return None
    if isinstance(v, Interval):
        return (v.start + v.end) / 2.0
    return float(v)


def position(p):
    if isinstance(p, (Rectangle, Circle, Polygon)):
        c = p.center
    elif isinstance(p, ShapeGroup):
        xs = [q for s in p.shapes for q in s.vertices] if p.shapes else [[0, 0]]
        c = [(min(x for x, _ in xs) + max(x for x, _ in xs)) / 2, (min(y for _, y in xs) + max(y for _, y in xs)) / 2]
    else:
        c = p
    return [float(c[0]), float(c[1])]


def extent(shape):
    if isinstance(shape, Rectangle):
        return shape.length, shape.width
    if isinstance(shape, Circle):
        return 2 * shape.radius, 2 * shape.radius
    verts = shape.vertices if isinstance(shape, Polygon) else [q for s in shape.shapes for q in s.vertices]
    xs = [v[0] for v in verts]
    ys = [v[1] for v in verts]
    return max(xs) - min(xs), max(ys) - min(ys)


def main():
    scenario, _ = CommonRoadFileReader(sys.argv[1]).open()
    network = scenario.lanelet_network
    try:
        country = SupportedTrafficSignCountry(scenario.scenario_id.country_id)
    except ValueError:
        country = SupportedTrafficSignCountry.ZAMUNDA
    interpreter = TrafficSignInterpreter(country, network)
    lanelets = []
    for l in network.lanelets:
        left = LineString(l.left_vertices[:, :2])
        right = LineString(l.right_vertices[:, :2])
        centre = l.center_vertices[:, :2]
        widths = [left.distance(Point(c)) + right.distance(Point(c)) for c in centre]
        try:
            limit = interpreter.speed_limit(frozenset([l.lanelet_id]))
        except (ValueError, TypeError):
            limit = None
        lanelets.append(
            {
                "id": l.lanelet_id,
                "centre": centre.tolist(),
                "widths": widths,
                "successors": sorted(l.successor),
                "predecessors": sorted(l.predecessor),
                "left": l.adj_left,
                "left_same": l.adj_left_same_direction,
                "right": l.adj_right,
                "right_same": l.adj_right_same_direction,
                "types": sorted(t.value for t in l.lanelet_type),
                "speed_limit": limit,
            }
        )
    obstacles = []
    for o in scenario.obstacles:
        if not isinstance(o, DynamicObstacle):
            continue
        states = [o.initial_state]
        if o.prediction is not None and hasattr(o.prediction, "trajectory"):
            states += list(o.prediction.trajectory.state_list)
        length, width = extent(o.obstacle_shape)
        obstacles.append(
            {
                "id": o.obstacle_id,
                "type": o.obstacle_type.value,
                "length": length,
                "width": width,
                "states": [
                    {
                        "step": int(num(s.time_step)),
                        "position": position(s.position),
                        "orientation": num(getattr(s, "orientation", None)),
                        "velocity": num(getattr(s, "velocity", None)),
                        "acceleration": num(getattr(s, "acceleration", None)),
                    }
                    for s in states
                ],
            }
        )
    json.dump({"dt": scenario.dt, "lanelets": lanelets, "obstacles": obstacles}, sys.stdout)


if __name__ == "__main__":
    main()
