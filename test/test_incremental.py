"""Incremental roadmap updates equal a full rebuild bit for bit, and recompute only what a change touches."""
from functools import lru_cache

import numpy as np
import pytest
from scipy import ndimage

from brm_ros.core.range_model import RangeModel
from brm_ros.planning.world import collision
from brm_ros.planning.roadmap.edges import edge_transfers, select_edges
from brm_ros.planning.roadmap.incremental import update_beacons, update_map
from brm_ros.planning.world.occupancy_map import OccupancyMap
from brm_ros.planning.roadmap.belief_roadmap import RoadmapParams, build_roadmap
from brm_ros.planning.roadmap.sampling import calibrate_density, sample_tiles
from brm_ros.planning.world.planning_world import PlanningWorld, obstacle_distance, sight_clearance
from planning_fixtures import empty_grid, random_world, two_corridor_world

ARRAYS = ("nodes", "edge_source", "edge_target", "edge_length", "out_start", "transfers")
GEOMETRY_ARRAYS = ("a", "b", "reverse", "lengths", "offsets")
STEP_ARRAYS = ("lengths", "offsets", "states_before", "controls", "states_after", "G", "R", "M", "visible")
SAMPLERS = ("uniform", "medial_axis")


def assert_same_graph(got, want):
    """Same nodes, edges, lengths, CSR, transfers and steps: np.array_equal, same shapes and dtypes."""
    for name in ARRAYS:
        a, b = getattr(got, name), getattr(want, name)
        assert a.shape == b.shape and a.dtype == b.dtype, name
        assert np.array_equal(a, b), name
    for name in GEOMETRY_ARRAYS:
        a, b = getattr(got.geometry, name), getattr(want.geometry, name)
        assert a.shape == b.shape and a.dtype == b.dtype, f"geometry.{name}"
        assert np.array_equal(a, b), f"geometry.{name}"
    for name in STEP_ARRAYS:                    # the steps both recompute from their geometry and world
        a, b = getattr(got.steps, name), getattr(want.steps, name)
        assert a.shape == b.shape and a.dtype == b.dtype, f"steps.{name}"
        assert np.array_equal(a, b), f"steps.{name}"


def params(sampler="uniform", **changes):
    values = dict(samples=160, k=6, sampler=sampler, seed=4, tile_size=2.0)
    values.update(changes)
    return RoadmapParams(**values)


@lru_cache(maxsize=None)
def base(sampler: str, short_range: bool = False):
    """random_world(3) (20 m × 12 m, 6 beacons; optionally 4 m beacon range) and its roadmap."""
    world = random_world(3)
    if short_range:
        world = PlanningWorld(world.occupancy_map, world.beacons, range_model=RangeModel(max_range=4.0))
    return world, build_roadmap(world, params(sampler))


def rebuilt_world(world: PlanningWorld, occupancy_map: OccupancyMap) -> PlanningWorld:
    return PlanningWorld(occupancy_map, world.beacons, noise=world.noise, range_model=world.range_model,
                 robot_radius=world.robot_radius, unknown_is_occupied=world.unknown_is_occupied,
                 occupied_min=world.occupied_min, beacon_ids=world.beacon_ids)


def with_data(world: PlanningWorld, edit) -> OccupancyMap:
    data = world.occupancy_map.data.copy()
    edit(data)
    return OccupancyMap(data, world.occupancy_map.resolution, world.occupancy_map.origin)


def add_box(data):                   # 2 m × 2 m box in the middle of the map
    data[50:70, 90:110] = 100


def remove_obstacle(data):           # one whole rectangle (not the border wall) cleared
    inner = data[1:-1, 1:-1] == 100
    labels, count = ndimage.label(inner)
    sizes = ndimage.sum(inner, labels, np.arange(1, count + 1))
    data[1:-1, 1:-1][labels == 1 + int(np.argmin(sizes))] = 0


def toggle_window(data):             # a 2 m × 2 m window on an obstacle edge, inverted
    rc = np.argwhere(data[21:-21, 21:-21] == 100)[0] + 21
    window = data[rc[0] - 10:rc[0] + 10, rc[1] - 10:rc[1] + 10]
    window[:] = np.where(window == 100, 0, 100)


# --- beacons ---------------------------------------------------------------------------------

BEACON_CHANGES = {
    "add": lambda b: np.vstack([b, [[10.3, 6.1]]]),
    "move": lambda b: np.vstack([b[:2], b[2] + [1.7, -0.9], b[3:]]),
    "remove": lambda b: np.delete(b, 1, axis=0),
    "add-two-remove-one": lambda b: np.vstack([np.delete(b, 4, axis=0), [[3.3, 3.3], [17.2, 9.4]]]),
}


@pytest.mark.parametrize("sampler", SAMPLERS)
@pytest.mark.parametrize("change", list(BEACON_CHANGES))
def test_beacon_update_equals_full_rebuild(sampler, change):
    world, roadmap = base(sampler)
    beacons = BEACON_CHANGES[change](world.beacons)
    updated, stats = update_beacons(roadmap, beacons)
    full = build_roadmap(world.with_beacons(beacons), roadmap.params, density=roadmap.density)
    assert_same_graph(updated, full)
    assert not stats.full_rebuild and stats.transfers_recomputed > 0
    assert updated.world.beacons.shape == beacons.shape


def test_beacon_update_by_id_and_reordering():
    world, roadmap = base("uniform")
    ids = [10, 11, 12, 13, 14, 15]
    with_ids = build_roadmap(world.with_beacons(world.beacons, ids), roadmap.params)
    moved = world.beacons.copy()
    moved[3] += [-1.2, 0.8]
    updated, stats = update_beacons(with_ids, moved, ids)
    assert_same_graph(updated, build_roadmap(world.with_beacons(moved, ids), roadmap.params,
                                             density=with_ids.density))
    assert stats.beacons_changed == 2 and updated.world.beacon_ids == tuple(ids)
    # Same positions, other order: nothing moved, but information sums beacons in order.
    order = [5, 0, 3, 1, 4, 2]
    updated, stats = update_beacons(roadmap, world.beacons[order])
    assert stats.beacons_changed == 0
    assert_same_graph(updated, build_roadmap(world.with_beacons(world.beacons[order]), roadmap.params,
                                             density=roadmap.density))


def test_local_beacon_move_recomputes_a_fraction_of_the_transfers():
    world, roadmap = base("uniform", short_range=True)
    moved = world.beacons.copy()
    moved[0] += [0.8, 0.5]
    updated, stats = update_beacons(roadmap, moved)
    assert_same_graph(updated, build_roadmap(world.with_beacons(moved), roadmap.params, density=roadmap.density))
    assert 0 < stats.transfers_recomputed < 0.4 * stats.edge_count
    assert stats.steps_updated < 0.4 * len(roadmap.steps.M)
    # Untouched edges keep their transfers; the edge geometry is the old arrays, shared.
    assert updated.geometry is roadmap.geometry
    assert np.mean(np.all(updated.transfers == roadmap.transfers, axis=(1, 2))) > 0.6


def test_unchanged_beacons_are_a_no_op():
    world, roadmap = base("uniform")
    updated, stats = update_beacons(roadmap, world.beacons.copy())
    assert stats.transfers_recomputed == 0 and stats.steps_updated == 0
    assert_same_graph(updated, roadmap)


def test_beacon_biased_sampler_falls_back_to_a_full_rebuild():
    world = random_world(3)
    roadmap = build_roadmap(world, params("beacon_biased"))
    moved = world.beacons.copy()
    moved[0] += [1.0, 1.0]
    updated, stats = update_beacons(roadmap, moved)
    assert stats.full_rebuild and "beacon_biased" in stats.reason
    assert_same_graph(updated, build_roadmap(world.with_beacons(moved), roadmap.params, density=roadmap.density))
    changed = with_data(world, add_box)
    updated, stats = update_map(roadmap, changed)
    assert stats.full_rebuild and "beacon_biased" in stats.reason
    assert_same_graph(updated, build_roadmap(rebuilt_world(world, changed), roadmap.params,
                                             density=roadmap.density))


# --- map -------------------------------------------------------------------------------------

MAP_CHANGES = {"add-box": add_box, "remove-obstacle": remove_obstacle, "toggle-2m-window": toggle_window}


@pytest.mark.parametrize("sampler", SAMPLERS)
@pytest.mark.parametrize("change", list(MAP_CHANGES))
def test_map_update_equals_full_rebuild(sampler, change):
    world, roadmap = base(sampler)
    changed = with_data(world, MAP_CHANGES[change])
    updated, stats = update_map(roadmap, changed)
    full = build_roadmap(rebuilt_world(world, changed), roadmap.params, density=roadmap.density)
    assert_same_graph(updated, full)
    assert not stats.full_rebuild and stats.cells_changed > 0 and stats.tiles_resampled > 0
    np.testing.assert_array_equal(updated.world.inflated, full.world.inflated)


@pytest.mark.parametrize("sampler", SAMPLERS)
def test_local_map_change_recomputes_a_fraction_of_the_transfers(sampler):
    world, roadmap = base(sampler, short_range=True)
    changed = with_data(world, add_box)
    updated, stats = update_map(roadmap, changed)
    assert_same_graph(updated, build_roadmap(rebuilt_world(world, changed), roadmap.params,
                                             density=roadmap.density))
    assert 0 < stats.transfers_recomputed < 0.4 * stats.edge_count
    assert stats.tiles_resampled < 0.3 * roadmap.sampling.tiles.count
    assert stats.nodes_resampled < 0.3 * roadmap.node_count


def test_kept_edges_are_rechecked_and_their_readings_patched():
    """Given nodes (no resampling): a wall cuts kept edges and shadows beacons; removing it restores them."""
    resolution = 0.1
    data = empty_grid(16.0, 8.0, resolution)
    world = PlanningWorld(OccupancyMap(data, resolution), [[2.0, 6.5], [14.0, 1.5]], range_model=RangeModel(max_range=9.0))
    xs, ys = np.meshgrid(np.arange(1.0, 15.5, 1.3), np.arange(1.0, 7.5, 1.3))
    nodes = np.column_stack([xs.ravel(), ys.ravel()]) + 0.01
    roadmap = build_roadmap(world, params(k=8), nodes=nodes)
    walled = with_data(world, lambda d: d.__setitem__((slice(30, 50), slice(75, 78)), 100))
    updated, stats = update_map(roadmap, walled)
    assert_same_graph(updated, build_roadmap(rebuilt_world(world, walled), roadmap.params, nodes=nodes))
    assert stats.edges_rechecked > 0 and stats.edges_removed > 0 and stats.edges_added == 0
    assert stats.steps_updated > 0 and stats.sight_lines_rechecked > stats.steps_updated
    back, stats = update_map(updated, world.occupancy_map)
    assert_same_graph(back, roadmap)
    assert stats.edges_added > 0 and stats.edges_rechecked > 0


def test_sequential_updates_equal_one_full_rebuild_with_the_first_density():
    world, roadmap = base("medial_axis")
    beacons = BEACON_CHANGES["move"](world.beacons)
    step1, _ = update_beacons(roadmap, beacons)
    changed = with_data(world, add_box)
    step2, _ = update_map(step1, changed)
    step3, _ = update_map(step2, with_data(world, lambda d: (add_box(d), remove_obstacle(d))))
    final_world = rebuilt_world(world.with_beacons(beacons), step3.world.occupancy_map)
    assert_same_graph(step3, build_roadmap(final_world, roadmap.params, density=roadmap.density))
    assert step3.density == roadmap.density


def test_old_roadmap_is_left_intact():
    world, roadmap = base("uniform")
    before = {name: getattr(roadmap, name).copy() for name in ARRAYS}
    steps_before = {name: getattr(roadmap.steps, name).copy() for name in STEP_ARRAYS}
    update_map(roadmap, with_data(world, toggle_window))
    update_beacons(roadmap, BEACON_CHANGES["add-two-remove-one"](world.beacons))
    for name, value in before.items():
        np.testing.assert_array_equal(getattr(roadmap, name), value)
    for name, value in steps_before.items():
        np.testing.assert_array_equal(getattr(roadmap.steps, name), value)
    assert roadmap.world is world


def test_unchanged_map_and_other_geometry():
    world, roadmap = base("uniform")
    updated, stats = update_map(roadmap, OccupancyMap(world.occupancy_map.data.copy(), 0.1))
    assert stats.transfers_recomputed == 0 and stats.pairs_checked == 0 and not stats.full_rebuild
    assert_same_graph(updated, roadmap)
    # Another resolution: full rebuild with the density of the new map.
    coarse = OccupancyMap(world.occupancy_map.data[::2, ::2].copy(), 0.2)
    updated, stats = update_map(roadmap, coarse)
    assert stats.full_rebuild and "resolution" in stats.reason
    assert_same_graph(updated, build_roadmap(rebuilt_world(world, coarse), roadmap.params))
    assert updated.node_count == roadmap.params.samples


# --- sampling, determinism, building blocks ---------------------------------------------------

@pytest.mark.parametrize("samples", [1, 9, 57, 160, 400])
def test_first_build_has_exactly_samples_nodes_at_the_calibrated_density(samples):
    world = random_world(5)
    nodes, sampling = sample_tiles(world, samples, "uniform", seed=3, tile_size=2.0)
    assert len(nodes) == samples and world.is_free(nodes).all()
    free_area = (~world.inflated).sum() * world.occupancy_map.resolution ** 2
    if samples >= 50:
        assert sampling.density == pytest.approx(samples / free_area, rel=0.1)
    # Every node lies in its tile.
    tile_of_node = np.repeat(np.arange(sampling.tiles.count), np.diff(sampling.tile_start))
    rc = world.occupancy_map.world_to_cell(nodes)
    np.testing.assert_array_equal((rc[:, 0] // sampling.tiles.cells) * sampling.tiles.cols
                                  + rc[:, 1] // sampling.tiles.cells, tile_of_node)


def test_calibrated_density_hits_the_total():
    rng = np.random.default_rng(0)
    for _ in range(20):
        area = rng.uniform(0, 4, 50) * (rng.random(50) < 0.8)
        area[:10] = 4.0                                  # many equal areas, as full tiles are
        offsets = rng.random(50)
        samples = int(rng.integers(1, 300))
        d = calibrate_density(samples, area, offsets)
        assert np.floor(d * area + offsets)[area > 0].sum() == samples


def test_same_seed_same_graph_other_seed_other_graph():
    world = two_corridor_world()
    a = build_roadmap(world, params("medial_axis", samples=120, seed=9))
    b = build_roadmap(world, params("medial_axis", samples=120, seed=9))
    c = build_roadmap(world, params("medial_axis", samples=120, seed=10))
    assert_same_graph(a, b)
    assert not np.array_equal(a.nodes, c.nodes)
    changed = with_data(world, add_box)
    assert_same_graph(update_map(a, changed)[0], update_map(b, changed)[0])


def test_tiles_far_from_a_change_keep_their_nodes():
    world, roadmap = base("uniform")
    updated, stats = update_map(roadmap, with_data(world, add_box))
    far = np.linalg.norm(roadmap.nodes - [10.0, 6.0], axis=1) > 4.0
    kept = {tuple(p) for p in updated.nodes.tolist()}
    assert all(tuple(p) in kept for p in roadmap.nodes[far].tolist())


def test_edge_transfers_do_not_depend_on_the_batch():
    _, roadmap = base("uniform")
    rng = np.random.default_rng(1)
    for size in (1, 3, 15, 16, 40):
        subset = np.sort(rng.choice(roadmap.edge_count, size, replace=False))
        np.testing.assert_array_equal(edge_transfers(select_edges(roadmap.steps, subset)), roadmap.transfers[subset])


@pytest.mark.parametrize("radius", [0.0, 0.2, 0.45])
def test_world_with_map_masks_equal_a_fresh_world(radius):
    world = PlanningWorld(random_world(7).occupancy_map, random_world(7).beacons, robot_radius=radius)
    def clear_inside(d):             # every obstacle but the border wall removed
        d[1:-1, 1:-1] = 0

    for edit in (add_box, remove_obstacle, toggle_window, clear_inside,
                 lambda d: d.__setitem__((60, 33), 100),                      # one cell
                 lambda d: d.__setitem__((slice(0, 5), slice(0, 40)), 0)):   # at the map corner
        changed = with_data(world, edit)
        fresh = rebuilt_world(world, changed)
        moved = world.with_map(changed)
        for name in ("obstacles", "inflated", "clearance", "distance"):
            np.testing.assert_array_equal(getattr(moved, name), getattr(fresh, name), err_msg=name)
    np.testing.assert_array_equal(collision.inflate(world.obstacles, radius, 0.1), world.inflated)
    np.testing.assert_array_equal(sight_clearance(world.occupancy_map, world.obstacles),
                                  sight_clearance(world.occupancy_map, world.obstacles,
                                                  obstacle_distance(world.obstacles)))


def tiled_site(seed: int, copies: int) -> PlanningWorld:
    """``copies`` × ``copies`` copies of random_world(seed) (20 m × 12 m at 10 cm) side by side, beacons of 4 m."""
    block = random_world(seed)
    rows, cols = block.occupancy_map.data.shape
    resolution = block.occupancy_map.resolution
    beacons = np.concatenate([block.beacons + [j * cols * resolution, i * rows * resolution]
                              for i in range(copies) for j in range(copies)])
    return PlanningWorld(OccupancyMap(np.tile(block.occupancy_map.data, (copies, copies)), resolution), beacons,
                         range_model=RangeModel(max_range=4.0))


@pytest.mark.parametrize("seed", [3, 5])
def test_map_update_work_follows_the_change_not_the_site(seed):
    """The same box added at the same place of a site one and nine blocks large: the nine-block roadmap has
    ~9× the edges but its update recomputes about as many transfers (and the same tiles); a larger box
    recomputes more. The nine-block update still equals a full rebuild."""
    recomputed = {}
    for copies in (1, 3):
        world = tiled_site(seed, copies)
        roadmap = build_roadmap(world, params(samples=160 * copies ** 2))
        for side in (10, 40):                                       # 1 m and 4 m boxes around (10 m, 6 m)
            data = world.occupancy_map.data.copy()
            data[60 - side // 2:60 + side // 2, 100 - side // 2:100 + side // 2] = 100
            changed = OccupancyMap(data, world.occupancy_map.resolution)
            updated, stats = update_map(roadmap, changed)
            assert not stats.full_rebuild and stats.cells_changed > 0
            recomputed[copies, side] = (stats.transfers_recomputed, stats.tiles_resampled, roadmap.edge_count)
            if copies == 3 and side == 40:
                assert_same_graph(updated, build_roadmap(rebuilt_world(world, changed), roadmap.params,
                                                         density=roadmap.density))
    for side in (10, 40):
        (small, small_tiles, small_edges), (large, large_tiles, large_edges) = recomputed[1, side], recomputed[3, side]
        assert large_edges > 7 * small_edges
        assert large_tiles == small_tiles
        assert 0 < large <= 1.5 * small + 20, recomputed
        assert large < 0.04 * large_edges, recomputed
    assert recomputed[3, 40][0] > recomputed[3, 10][0]
