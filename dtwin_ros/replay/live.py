"""The trip player and the validator as hooks of the graph engines (`run_composed(...,
source_factory=, extra_nodes=)`): `LiveReplay(prepared).hooks()`; the nodes it made stay
reachable afterwards (`.player`, `.validator`: e.g. `validator.snapshot()` after the run).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from rclpy.context import Context

from dtwin_ros.engines.graph import GraphSpec
from dtwin_ros.nodes.harness.player import Progress, TripPlayer
from dtwin_ros.nodes.validation.validator import Validator
from dtwin_ros.replay.prepare import PreparedTrip


def trip_distance(prepared: PreparedTrip, start_offset_s: float = 0.0) -> Callable[[float], float]:
    """Sim time (s, from the offset) -> measured distance so far, m: the smoothed GPS path of
    Section 3 (Table 2), as the offline report's Wh/km uses."""
    road = prepared.road
    t0_s = prepared.sim_start_s + start_offset_s
    x0_m = float(np.interp(t0_s, road.time_s, road.distance_m))

    def distance_m(t_s: float) -> float:
        return float(np.interp(t0_s + t_s, road.time_s, road.distance_m)) - x0_m

    return distance_m


class LiveReplay:
    """Factories for a TripPlayer (the source) and a Validator (an extra node) of one trip."""

    def __init__(self, prepared: PreparedTrip, progress: Progress | None = None,
                 extra_nodes: tuple[Callable[[GraphSpec, Context], Any], ...] = ()) -> None:
        self.prepared = prepared
        self.progress = progress
        self.more = extra_nodes
        self.player: TripPlayer | None = None
        self.validator: Validator | None = None

    def make_player(self, spec: GraphSpec, context: Context) -> TripPlayer:
        self.player = TripPlayer(self.prepared, spec.options, progress=self.progress,
                                 context=context)
        return self.player

    def make_validator(self, spec: GraphSpec, context: Context) -> Validator:
        self.validator = Validator(spec.options.dt_s, record_every=spec.record_every,
                                   battery=self.prepared.models.battery,
                                   distance_m_at=trip_distance(self.prepared), context=context)
        return self.validator

    def hooks(self) -> dict[str, Any]:
        """Keyword arguments for run_composed (and run_distributed once it takes them)."""
        return {'source_factory': self.make_player,
                'extra_nodes': (self.make_validator, *self.more)}
