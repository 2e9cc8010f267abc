#!/usr/bin/env python3
"""OR-Tools routing peer for `mavfleet bench --scale` (run from .venv, made by scripts/setup.sh).

Reads one routing problem as JSON on stdin (written by mavfleet's io/peer.rs) and writes the
routes it finds as JSON on stdout. The problem: shortest-path lengths between key points (the
vehicle starts, then the waypoints; null = unreachable), per-vehicle speeds, the vehicles
allowed at each waypoint, return_to_start, n_max, t_max, every_vehicle_used, the integer cost
scale, the global span coefficient and the time limit.

The model is the usual OR-Tools min-max set-up: one transit matrix per vehicle (travel time =
length / speed, in integer units), arc costs = travel time (the sum objective), a "time"
dimension whose global span cost (coefficient * longest route) gives the min-max term, a
count dimension for n_max and every_vehicle_used, and each waypoint's vehicle variable
restricted to its allowed vehicles (capabilities). Open paths end at a dummy node reached at
no cost. First solution PATH_CHEAPEST_ARC, then Guided Local Search until the time limit.
mavfleet re-evaluates the returned routes with its own J, so only the routes matter.
"""

import json
import resource
import sys
import time

from ortools.constraint_solver import pywrapcp, routing_enums_pb2

# Cost of an unreachable leg, in integer units (never chosen: no allowed vehicle needs it).
UNREACHABLE = 10**12


def solve(p):
    nv = len(p["speeds"])
    nw = p["waypoints"]
    ret = p["return_to_start"]
    end_node = nv + nw
    nodes = nv + nw + (0 if ret else 1)
    starts = list(range(nv))
    ends = starts if ret else [end_node] * nv
    manager = pywrapcp.RoutingIndexManager(nodes, nv, starts, ends)
    routing = pywrapcp.RoutingModel(manager)
    scale = p["scale"]
    length = p["length"]

    def matrix(v):
        inv = scale / p["speeds"][v]
        rows = []
        for a in range(nodes):
            row = []
            for b in range(nodes):
                if a == end_node or b == end_node:
                    row.append(0)
                else:
                    d = length[a][b]
                    row.append(UNREACHABLE if d is None else int(round(d * inv)))
            rows.append(row)
        return rows

    transits = [routing.RegisterTransitMatrix(matrix(v)) for v in range(nv)]
    for v in range(nv):
        routing.SetArcCostEvaluatorOfVehicle(transits[v], v)
    t_max = p.get("t_max")
    horizon = int(t_max * scale) if t_max is not None else 2**62
    routing.AddDimensionWithVehicleTransits(transits, 0, horizon, True, "time")
    routing.GetDimensionOrDie("time").SetGlobalSpanCostCoefficient(p["span_coefficient"])
    for w, allowed in enumerate(p["allowed"]):
        if len(allowed) < nv:
            # SetAllowedVehiclesForIndex's Python binding rejects every list in 9.15 (its
            # absl::Span typemap); restricting the vehicle variable is the documented equivalent
            # (-1 = unperformed, which a mandatory node never is).
            routing.VehicleVar(manager.NodeToIndex(nv + w)).SetValues([-1] + allowed)
    n_max = p.get("n_max")
    if n_max is not None or p["every_vehicle_used"]:
        one = routing.RegisterUnaryTransitCallback(
            lambda i: 1 if nv <= manager.IndexToNode(i) < nv + nw else 0
        )
        routing.AddDimension(one, 0, n_max if n_max is not None else nw, True, "count")
        if p["every_vehicle_used"]:
            count = routing.GetDimensionOrDie("count")
            for v in range(nv):
                count.CumulVar(routing.End(v)).SetMin(1)

    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = routing_enums_pb2.FirstSolutionStrategy.PATH_CHEAPEST_ARC
    params.local_search_metaheuristic = (
        routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
    )
    params.time_limit.FromMilliseconds(int(p["seconds"] * 1000))
    started = time.monotonic()
    solution = routing.SolveWithParameters(params)
    solve_s = time.monotonic() - started
    routes = None
    if solution is not None:
        routes = []
        for v in range(nv):
            route = []
            index = routing.Start(v)
            while not routing.IsEnd(index):
                node = manager.IndexToNode(index)
                if nv <= node < nv + nw:
                    route.append(node - nv)
                index = solution.Value(routing.NextVar(index))
            routes.append(route)
    return routes, solve_s


def main():
    problem = json.load(sys.stdin)
    routes, solve_s = solve(problem)
    peak_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    json.dump({"routes": routes, "solve_s": solve_s, "peak_kb": peak_kb}, sys.stdout)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
