"""Configuration of the tree-likeness check:
a light module (no scipy), so loading the station's configuration
does not import the algorithm (`pipeline.tree_likeness`)."""

from __future__ import annotations

from dataclasses import dataclass

from config_field import opt


@dataclass(frozen=True)
class TreeLikenessConfig:
    enabled: bool = opt(
        True, "test whether the skeleton and cloud look like a tree (not: verdict never FAIL "
        "for it)"
    )
    max_local_dimension: float = opt(
        2.5, "median local dimension of the cloud (log2 of the neighbour count ratio "
        "between 2r and r) above this: the points fill a volume (noise), not a tree's "
        "surfaces (trees 1.7-2.2, noise 2.8-2.9)",
        min=0.0, max=3.0
    )
    dimension_neighbours: int = opt(
        16, "local dimension: r is at least the distance to this neighbour", min=2
    )
    dimension_min_scale: float = opt(
        0.02, "local dimension: r is at least this (above sensor noise), m", min=0.0
    )
    dimension_samples: int = opt(4000, "points sampled (seeded) for the local dimension", min=100)
    min_shell_fraction: float = opt(
        0.52, "at least this fraction of the points must lie on a shell around their node's "
        "axis (within shell_tolerance of the node's median radius)",
        min=0.0, max=1.0
    )
    shell_tolerance: float = opt(
        0.35, "shell: |radial distance - node's median| within this fraction of the median "
        "(at least shell_min_width)",
        min=0.0, max=2.0
    )
    shell_min_width: float = opt(
        0.004, "shell: the least half-width accepted, for thin branches and sensor noise, m",
        min=0.0
    )
    min_straightness: float = opt(
        0.90, "length-weighted mean chord / arc ratio of the skeleton's chains between forks "
        "must reach this",
        min=0.0, max=1.0
    )
    max_forks_per_metre: float = opt(
        5.0, "more forks per metre of skeleton than this is not a tree", min=0.0
    )
    max_taper_correlation: float = opt(
        -0.2, "the rank correlation of measured radius with distance from the root must be "
        "below this (radii decrease toward the tips)",
        min=-1.0, max=1.0
    )
    taper_min_trunk_radius: float = opt(
        0.025, "the taper cue is not applied to a tree whose measured trunk ring is at most "
        "this thick: a young tree's thin wood measures at the sensor's noise floor (72 "
        "simulated young trees, 1.3-2.5 cm trunks: rank correlation -0.86 to -0.04; every "
        "non-tree has no ring and keeps the cue), m; 0: always applied",
        min=0.0
    )
    stem_height: float = opt(
        0.2, "the base cue counts the skeleton's edges crossing a horizontal plane this "
        "high above the root, m",
        min=0.0
    )
    max_stem_crossings: int = opt(
        10, "more edges than this crossing the plane above the root: not one stem "
        "(simulated and real trees 1-5, bushes 14-56)",
        min=1
    )
    max_planar_fraction: float = opt(
        0.2, "more of the sampled points than this on a plane (at one of planar_scales): "
        "walls and roofs, not wood (real and simulated trees 0.00-0.06, AdTree's house "
        "0.37-0.46)",
        min=0.0, max=1.0
    )
    planar_scales: tuple[float, ...] = opt(
        (0.6, 0.8, 1.0), "neighbourhood radii at which planarity is measured, m (the largest "
        "fraction counts; smaller ones see a big trunk's side as flat: WoodSKE LP 0.30 at "
        "0.15-0.3 m)", length=3, min=0.01
    )
    planar_samples: int = opt(300, "points sampled (seeded) for the planarity cue", min=50)
    min_failed_cues: int = opt(
        2, "the cloud is not a tree when at least this many cues fail", min=1, max=6
    )
