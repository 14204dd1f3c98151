"""Dumps what lanelet2 (the PyPI wheel, the reference implementation) reads from a Lanelet2 map,
as JSON on stdout, for rulesim's importer cross-check (tests/tests/lanelet2.rs).

usage: python lanelet2_dump.py MAP.osm LAT LON

Per lanelet: its id, 2-d length, centerline points, the width at each centerline point
(distance to the left plus to the right bound), the bounds' first points, the lanelets following
it and its left/right neighbours in the routing graph of German vehicle rules (lane change
allowed), and the adjacent ones (no lane change)."""

import json
import sys

import lanelet2
from lanelet2.geometry import distance, length2d, to2D
from lanelet2.io import Origin
from lanelet2.projection import UtmProjector


def main():
    path, lat, lon = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
    proj = UtmProjector(Origin(lat, lon))
    lmap, errors = lanelet2.io.loadRobust(path, proj)
    rules = lanelet2.traffic_rules.create(
        lanelet2.traffic_rules.Locations.Germany,
        lanelet2.traffic_rules.Participants.Vehicle,
    )
    graph = lanelet2.routing.RoutingGraph(lmap, rules)
    out = []
    for ll in sorted(lmap.laneletLayer, key=lambda l: l.id):
        left2, right2 = to2D(ll.leftBound), to2D(ll.rightBound)
        centre = [to2D(p) for p in ll.centerline]
        opt = lambda x: None if x is None else x.id
        out.append(
            {
                "id": ll.id,
                "length": length2d(ll),
                "centerline": [[p.x, p.y] for p in centre],
                "widths": [distance(left2, p) + distance(right2, p) for p in centre],
                "left_start": [left2[0].x, left2[0].y],
                "right_start": [right2[0].x, right2[0].y],
                "following": sorted(l.id for l in graph.following(ll, False)),
                "left": opt(graph.left(ll)),
                "right": opt(graph.right(ll)),
                "adjacent_left": opt(graph.adjacentLeft(ll)),
                "adjacent_right": opt(graph.adjacentRight(ll)),
            }
        )
    json.dump({"errors": [str(e) for e in errors], "lanelets": out}, sys.stdout)


if __name__ == "__main__":
    main()
