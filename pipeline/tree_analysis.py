"""Tree cloud -> skeleton, trunk/primary/lateral labels, pruning points and models.

The steps of the paper's sections 3-5 in order: space colonization, skeleton analysis,
pipe-model radii from the root radius (configured, or estimated from the lowest trunk
slice), the cone model before and after the cut, and the alpha-shape surface; then how
the cloud sits around the skeleton: the tree-likeness cues, the unreached fraction and
each pruning point's flags. Pure.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from pipeline.clutter_members import cut_ground_members
from pipeline.cut_on_wood import place_cuts_on_wood
from pipeline.cylinder_mesh import MeshConfig, alpha_shape_mesh, cone_mesh, prune_with_radii
from pipeline.detour_rehang import rehang_detours
from pipeline.image_edge import ViewPicture
from pipeline.leaf_blobs import find_leaf_blobs
from pipeline.leaf_clusters import cut_leaf_clusters
from pipeline.pipe_model import ModelConfig, RootRadiusFit, estimate_root_radius, pipe_radii
from pipeline.pruning_flags import Box, flag_pruning_points
from pipeline.skeleton_analysis import AnalysisConfig, TreeStructure, analyse_skeleton
from pipeline.skeleton_errors import RootRadiusError
from pipeline.skeleton_fit import fit_points
from pipeline.space_colonization import Skeleton, SkeletonConfig, grow_skeleton
from pipeline.standing_members import StandingMember, standing_members
from pipeline.structure_doubts import structure_doubts
from pipeline.tree_likeness import (
    TreeLikeness,
    TreeLikenessConfig,
    cloud_dimension,
    tree_likeness,
)
from pipeline.twin_chains import merge_twin_chains
from pipeline.unreached_branches import UnreachedBranch, unreached_branches

# Mean of the three hand-measured root radii in the paper (4.1, 3.4, 4.0 cm): used only
# when the trunk slice cannot give an estimate, and said so in the notes.
FALLBACK_ROOT_RADIUS = 0.0383

Mesh = tuple[np.ndarray, np.ndarray]  # vertices (V, 3), triangles (T, 3)


@dataclass
class TreeResult:
    skeleton: Skeleton
    structure: TreeStructure
    radii: np.ndarray
    root_radius: float
    root_radius_source: str  # "configured", "estimated" or "fallback"
    root_fit: RootRadiusFit | None
    model: Mesh
    pruned_skeleton: Skeleton
    pruned_radii: np.ndarray
    pruned_model: Mesh
    surface: Mesh | None
    likeness: TreeLikeness | None = None
    unreached_fraction: float = 0.0  # of the cloud's points, no node ever reached them
    apart_fraction: float = 0.0  # of the cloud's points, in clusters apart from the tree
    tree_unreached_fraction: float = 0.0  # of the rest (the tree's), not reached
    standing_fraction: float = 0.0  # of the cloud's points, unreached in standing members
    # Posts and other trunks among the points the final skeleton does not reach
    standing_members: tuple[StandingMember, ...] = ()
    # Reasons for CHECK about the structure as a whole (a primary that may be missing)
    doubts: tuple[str, ...] = ()
    leaf_blobs: int = 0  # detached dead-leaf clusters left out of the growth
    leaf_blob_mask: np.ndarray | None = None  # (N,) over the input cloud; None: no blob
    # Branch-shaped clusters near the tree the skeleton never reached (a hidden base)
    unreached_branches: tuple[UnreachedBranch, ...] = ()
    timings_s: dict[str, float] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    @property
    def leaf_blob_points(self) -> int:
        return 0 if self.leaf_blob_mask is None else int(np.count_nonzero(self.leaf_blob_mask))

    @property
    def leaf_blob_fraction(self) -> float:
        """Of the cloud's points, in leaf blobs (not grown into)."""
        mask = self.leaf_blob_mask
        return self.leaf_blob_points / len(mask) if mask is not None and len(mask) else 0.0


def analyse_tree(
    points: np.ndarray,
    skeleton_cfg: SkeletonConfig,
    analysis_cfg: AnalysisConfig,
    model_cfg: ModelConfig,
    mesh_cfg: MeshConfig,
    likeness_cfg: TreeLikenessConfig | None = None,
    crop_box: Box | None = None,
    seed: int = 0,
    workers: int = 1,
    pictures: Sequence[ViewPicture] = (),
) -> TreeResult:
    """`crop_box`: the pass-through box the cloud was cut to (tips at its faces are
    flagged far_end_unseen), None when the cloud was not cut. `pictures`: the views' depth
    pictures the cloud came through (tips at their edges are flagged far_end_unseen);
    none for a cloud from elsewhere. `workers`: threads for the
    local-dimension queries (the same result with any number)."""
    timings: dict[str, float] = {}
    notes: list[str] = []
    t = time.perf_counter()

    def tick(name: str) -> None:
        nonlocal t
        now = time.perf_counter()
        timings[name] = now - t
        t = now

    likeness_cfg = likeness_cfg or TreeLikenessConfig()
    dimension = cloud_dimension(points, likeness_cfg, seed, workers)  # NotATreeError: noise
    cloud = points
    blobs = find_leaf_blobs(cloud, skeleton_cfg)
    if blobs.blobs:  # dead leaves, not wood: the skeleton is grown and fitted without them
        points = cloud[~blobs.mask]
        notes.append(f"{blobs.points} points in {blobs.blobs} detached cluster"
                     f"{'s' if blobs.blobs > 1 else ''} filling a volume (dead leaves, not "
                     "wood) were left out of the skeleton: the wood behind them is not seen")
    skeleton = grow_skeleton(points, skeleton_cfg)
    tick("skeleton")
    if skeleton.stop_reason != "converged":
        notes.append(f"skeleton growth ended by {skeleton.stop_reason}")
    if skeleton.apart_points:
        notes.append(f"{skeleton.apart_points} points apart from the tree (more than "
                     f"{skeleton_cfg.apart_distance * 100:.0f} cm from the skeleton: "
                     "neighbouring trees, clutter) were left out")
    within = skeleton.unreached_points - skeleton.apart_points - skeleton.standing_points
    if within > 0:
        notes.append(f"{within} points within "
                     "reach of the skeleton were not grown into (hidden or unbridged parts, "
                     "leaves, clutter beside the tree)")
    grown = skeleton
    clutter = cut_ground_members(skeleton, analysis_cfg)
    skeleton = clutter.skeleton
    if clutter.removed_nodes:
        notes.append(f"{clutter.removed_nodes} skeleton nodes ({clutter.removed_length:.2f} m) "
                     "running down to the ground were cut away: a post or weeds, not wood")
    notes.extend(clutter.kept_doubts)
    # The radius growth used (scaled with the trunk on a big tree), not the configured one:
    # with the paper's 8.2 cm a big tree's trunk surface would count as unreached.
    search_radius = float(skeleton.parameters.get("search_radius", skeleton_cfg.search_radius))
    leaves = cut_leaf_clusters(skeleton, points, analysis_cfg, search_radius)
    skeleton = leaves.skeleton
    if leaves.removed_chains:
        notes.append(f"{leaves.removed_chains} short branching side chain"
                     f"{'s' if leaves.removed_chains > 1 else ''} on 3-D scattered points "
                     f"({leaves.removed_length:.2f} m) taken for dead-leaf clusters and removed")

    root = skeleton.nodes[int(skeleton.roots[0])]
    fit: RootRadiusFit | None = None
    if model_cfg.root_radius is not None:
        root_radius, source = float(model_cfg.root_radius), "configured"
    else:
        try:
            root_radius, fit = estimate_root_radius(points, root, model_cfg)
            source = "estimated"
        except RootRadiusError as exc:
            root_radius, source = FALLBACK_ROOT_RADIUS, "fallback"
            notes.append(f"root radius not estimated ({exc}): used {root_radius * 100:.2f} cm; "
                         "measure it and set model.root_radius")
    radii = pipe_radii(skeleton, root_radius, model_cfg)
    cloud_fit = fit_points(skeleton, points, search_radius)
    twins = merge_twin_chains(skeleton, cloud_fit.node_radius, analysis_cfg)
    if twins.merged_lengths:
        skeleton = twins.skeleton
        radii = pipe_radii(skeleton, root_radius, model_cfg)
        cloud_fit = fit_points(skeleton, points, search_radius)
        notes.append(f"{len(twins.merged_lengths)} pair(s) of twin chains on a thick stem "
                     "merged into one (" + ", ".join(f"{s * 100:.0f}" for s in
                                                     twins.merged_lengths) + " cm)")
    structure = analyse_skeleton(skeleton, analysis_cfg, radii, cloud_fit.node_radius)
    rehung = rehang_detours(skeleton, structure, analysis_cfg)
    if rehung.moved:  # a primary's far part hung off a lateral: on its own line again
        skeleton = rehung.skeleton
        radii = pipe_radii(skeleton, root_radius, model_cfg)
        cloud_fit = fit_points(skeleton, points, search_radius)
        structure = analyse_skeleton(skeleton, analysis_cfg, radii, cloud_fit.node_radius,
                                     frozenset(rehung.moved))
        spans = ", ".join(f"{s * 100:.0f}" for s in rehung.spans)
        notes.append(f"{len(rehung.moved)} primary far part{'s' if len(rehung.moved) > 1 else ''}"
                     f" grown from a lateral hung back on the primary's line across a hidden "
                     f"stretch ({spans} cm bridged)")
    notes.extend(_rejected_notes(structure, analysis_cfg))
    structure, moved_cuts = place_cuts_on_wood(structure, points, analysis_cfg)
    # Posts and other trunks the final skeleton does not reach (also a post it grew onto
    # and was cut back from): no hidden wood beyond a tip.
    standing, members = standing_members(points, cloud_fit.distance > search_radius,
                                         float(root[2]), skeleton_cfg)
    if members:
        notes.append(_standing_note(members, root))
    # clutter junctions: node indices of the skeleton before the leaf cut and the merge
    junctions = twins.reindex(leaves.reindex(clutter.junctions))
    structure = flag_pruning_points(structure, skeleton, points, cloud_fit, search_radius,
                                    crop_box, analysis_cfg, junctions,
                                    cloud[blobs.mask], moved_cuts, pictures, standing)
    doubts = structure_doubts(structure, skeleton, cloud_fit, analysis_cfg)
    missed = unreached_branches(points, cloud_fit.distance, search_radius,
                                float(skeleton.parameters.get("point_spacing", 0.005)),
                                skeleton_cfg.apart_distance, analysis_cfg,
                                skeleton.nodes[list(structure.trunk)], root_radius)
    likeness = tree_likeness(skeleton, points, cloud_fit, likeness_cfg, seed, dimension,
                             grown)
    tick("analysis")
    model = cone_mesh(skeleton, radii, mesh_cfg)
    pruned, pruned_radii = prune_with_radii(skeleton, structure, radii)
    pruned_model = cone_mesh(pruned, pruned_radii, mesh_cfg)
    tick("model")
    surface = alpha_shape_mesh(cloud, mesh_cfg) if mesh_cfg.alpha_shape else None
    tick("surface")
    return TreeResult(
        skeleton=skeleton, structure=structure, radii=radii, root_radius=root_radius,
        root_radius_source=source, root_fit=fit, model=model, pruned_skeleton=pruned,
        pruned_radii=pruned_radii, pruned_model=pruned_model, surface=surface,
        likeness=likeness,
        unreached_fraction=(skeleton.unreached_points + blobs.points) / max(len(cloud), 1),
        apart_fraction=skeleton.apart_points / max(len(cloud), 1),
        tree_unreached_fraction=skeleton.tree_unreached_fraction,
        standing_fraction=skeleton.standing_points / max(len(cloud), 1),
        standing_members=members, doubts=doubts,
        leaf_blobs=blobs.blobs, leaf_blob_mask=blobs.mask if blobs.blobs else None,
        unreached_branches=missed,
        timings_s=timings, notes=notes,
    )


def _standing_note(members: Sequence[StandingMember], root: np.ndarray) -> str:
    where = ", ".join(f"{np.hypot(m.centre_xy[0] - root[0], m.centre_xy[1] - root[1]):.2f} m "
                      f"from the trunk, {m.top - m.bottom:.1f} m tall" for m in members)
    n = sum(m.points for m in members)
    return (f"{n} points in {len(members)} standing member{'s' if len(members) > 1 else ''} "
            f"({where}: a post or another tree's trunk) the skeleton did not reach were "
            "left out of the tree")


def _rejected_notes(structure: TreeStructure, cfg: AnalysisConfig) -> list[str]:
    """Candidates the length rule rejected that are long enough to be real branches
    (at least short_primary_min_length): said, not dropped silently."""
    floor = cfg.short_primary_min_length
    long = sorted((r.length for r in structure.rejected if floor > 0 and r.length >= floor),
                  reverse=True)
    if not long:
        return []
    sizes = ", ".join(f"{x:.2f}" for x in long)
    return [f"{len(long)} branch{'es' if len(long) > 1 else ''} from the trunk ({sizes} m) "
            f"under the {cfg.min_primary_length * 100:.0f} cm primary rule and short beside "
            "the tree's primaries: taken for stubs, no cut"]
