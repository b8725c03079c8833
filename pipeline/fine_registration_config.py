"""Configuration of fine registration:
a light module (no scipy), so loading the station's configuration
does not import the algorithm (`pipeline.fine_registration`)."""

from __future__ import annotations

from dataclasses import dataclass

from config_field import opt


@dataclass(frozen=True)
class FineRegistrationConfig:
    enabled: bool = opt(
        False, "run the fine (ICP) stage after the balls (off: on the benchmark it was never "
        "kept, 0 of 20 trees; see docs/pipeline-registration.md)"
    )
    metric: str = opt(
        "point_to_plane", "ICP error metric", choices=["point_to_plane", "point_to_point"]
    )
    normal_neighbours: int = opt(16, "neighbours for normals and curvature", min=3)
    curvature_tolerance: float = opt(
        0.04, "pairs need |curvature difference| below this (surface variation)", min=0.0, max=1.0
    )
    normal_gate_deg: float = opt(
        45.0, "largest angle between the camera-facing normals of a pair, degrees; 180 turns "
        "the gate off",
        min=0.0, max=180.0
    )
    initial_gate: float = opt(0.02, "first pair distance gate, metres", min=0.001, max=0.5)
    final_gate: float = opt(0.006, "the gate shrinks to this, metres", min=0.0005, max=0.5)
    gate_shrink: float = opt(0.85, "gate factor per iteration", min=0.1, max=1.0)
    huber_scale: float = opt(0.003, "Huber kernel scale of the residuals, metres", min=0.0001)
    max_iterations: int = opt(30, "ICP iterations at most", min=1, max=500)
    convergence: float = opt(
        2e-5, "stop when an update moves points by less than this, metres", min=0.0
    )
    max_source_points: int = opt(15000, "random subset of the moving view used (seeded)", min=100)
    ball_anchor_weight: float = opt(
        50.0, "weight of each matched ball centre in the ICP, in surface pairs (0: plain "
        "ICP); anchors the directions the small overlap leaves free",
        min=0.0
    )
    min_pairs: int = opt(100, "fewer pairs than this: no fine result", min=6)
    overlap_gate: float = opt(0.01, "pair distance gate of the overlap RMSE, metres", min=0.001)
    max_ball_residual_increase: float = opt(
        0.001, "fine result kept only if the worst ball residual grows by less than this, "
        "metres",
        min=0.0
    )
    min_rmse_improvement: float = opt(
        0.03, "fine result kept only if the overlap RMSE drops by this fraction", min=0.0, max=1.0
    )
