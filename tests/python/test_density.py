"""The entry points' density knob (scanquad.density), their forward-only progress
(scanquad.progress) and where results go (scanquad.placement): issue 24."""

import numpy as np
import pytest

import scanquad
from scanquad import density, placement, pointio, progress
from sq_helpers import BUNNY, assert_guarantees, cgal_points, sphere


@pytest.fixture(scope="module")
def scans(tmp_path_factory):
    """Two real scans: the bundled bunny (37706 points) and CGAL's kitten (5210 points)."""
    found = {"bunny": pointio.read_points(BUNNY)}
    kitten = cgal_points("data/points_3/kitten.xyz", tmp_path_factory.mktemp("cgal"))
    if kitten is not None:
        found["kitten"] = kitten
    return found


# ------------------------------------------------------------------------ edge length

@pytest.mark.parametrize("scan,preset,lengths", [
    ("bunny", "raw", (0.03, 0.05, 0.08)),
    ("kitten", "raw", (0.03, 0.05, 0.08)),
    ("kitten", "quality", (0.05, 0.08)),
])
def test_edge_length_is_met_within_ten_percent_on_real_scans(scans, scan, preset, lengths):
    if scan not in scans:
        pytest.skip("CGAL's data set is not installed")
    points = scans[scan]
    for length in lengths:
        mesh = density.quad_mesh(points, "edge_length", length, scanquad.PRESETS[preset])
        mean = density.mean_edge_length(mesh.vertices, mesh.quads)
        assert abs(mean / length - 1) <= 0.10, (scan, preset, length, mean)
        asked = mesh.report["density"]
        assert asked["mode"] == "edge_length" and asked["value"] == length
        assert asked["mean_edge_length"] == pytest.approx(mean) and 1 <= asked["runs"] <= density.EDGE_RUNS
        assert len(mesh.quads) == pytest.approx(asked["target_faces"], abs=8)
        assert_guarantees(mesh) if preset == "raw" else None


def test_the_first_face_count_comes_from_the_surface(scans):
    # the bunny's surface, from the cells its samples occupy, is about 1.9 square units
    faces = density.faces_for_edge_length(scans["bunny"], 0.05)
    area = scanquad.api._load_native().surface_area(np.asarray(scans["bunny"], dtype=np.float64))["area"]
    assert 1.5 < area < 2.5
    assert faces == round(density.EDGE_FACTOR ** 2 * area / 0.05 ** 2)
    assert density.faces_for_edge_length(scans["bunny"] * 2.0, 0.1) == pytest.approx(faces, rel=0.02)
    for bad in (0, -1.0, float("nan"), float("inf"), "5", True):
        with pytest.raises(ValueError, match="edge_length"):
            density.faces_for_edge_length(scans["bunny"], bad)


def test_a_face_count_and_a_leaf_size_mean_the_same_for_every_preset():
    points = sphere(6000)
    assert density.api_density("faces", 800) == {"target_faces": 800}
    assert density.api_density("leaf_size", 25, subdivision_levels=1) == {"target_faces": None,
                                                                          "leaf_size": 100}
    with pytest.raises(ValueError, match="density mode"):
        density.api_density("ratio", 0.5)
    raw = density.quad_mesh(points, "leaf_size", 25, scanquad.PRESETS["raw"])
    quality = density.quad_mesh(points, "leaf_size", 25, scanquad.PRESETS["quality"])
    # 6000 / 25: 256 leaves, 64 tiles, 254 faces; the quality preset: 16 tiles, subdivided
    assert len(raw.quads) == 254 and len(quality.quads) == 4 * (4 * 16 - 2)
    assert quality.report["density"] == {"mode": "leaf_size", "value": 25, "target_faces": None}


def test_edge_length_runs_can_be_cancelled():
    calls = []

    def progress(stage, fraction):
        calls.append(stage)
        return stage != "edge_length_run"

    with pytest.raises(scanquad.Cancelled):
        density.quad_mesh(sphere(4000), "edge_length", 0.01, scanquad.PRESETS["raw"], progress=progress)
    assert calls[-1] == "edge_length_run" and "fillup" in calls  # the first run ran


# ------------------------------------------------------------------------ progress

def _record(points_per_job, options, mode="faces", value=300):
    model = progress.RunProgress([len(p) for p in points_per_job], options, mode == "edge_length")
    seen = []
    for index, points in enumerate(points_per_job):
        model.start_job(index)
        density.quad_mesh(points, mode, value, options,
                          progress=lambda s, f: seen.append((index, s, model.update(s, f))) or True)
        model.finish_job()
        seen.append((index, "done", model.fraction))
    return seen


@pytest.mark.parametrize("preset", ["raw", "detail", "quality"])
def test_progress_only_moves_forward_over_jobs_stages_and_pieces(preset):
    pair = np.concatenate([sphere(3000, seed=1), sphere(3000, seed=2) + [5.0, 0.0, 0.0]])
    options = dict(scanquad.PRESETS[preset], topology="auto")
    seen = _record([pair, sphere(2000, seed=3)], options)
    fractions = [f for _, _, f in seen]
    assert fractions == sorted(fractions) and fractions[-1] == 1.0
    # the first job's share is its share of the points (6000 of 8000), reached when it ends
    first_end = next(f for i, s, f in seen if i == 0 and s == "done")
    assert first_end == pytest.approx(0.75)
    assert max(f for i, s, f in seen if i == 0 and s != "done") <= 0.75
    # the stages start again for each piece (each stage reports its start and its end)
    stages = [s for _, s, _ in seen]
    starts = [s for k, s in enumerate(stages) if k == 0 or stages[k - 1] != s]
    assert starts.count("input") == 3  # two pieces, then the second job's one


def test_progress_of_edge_length_runs_keeps_moving_forward():
    seen = _record([sphere(4000)], scanquad.PRESETS["raw"], "edge_length", 0.05)
    fractions = [f for _, _, f in seen]
    assert fractions == sorted(fractions) and fractions[-1] == 1.0


def test_stage_names_of_the_pipeline_are_all_known():
    # every stage the pipeline reports has a share and words for the status line
    seen = _record([sphere(3000)], dict(scanquad.PRESETS["quality"], topology="auto"))
    for _, stage, _ in seen:
        if stage != "done":
            assert stage in progress.STAGE_COST and stage in progress.STAGE_TEXT, stage


# ------------------------------------------------------------------------ placement

def test_recentre_offset():
    near = sphere(1000)
    assert np.array_equal(placement.recentre_offset(near), np.zeros(3))
    assert np.array_equal(placement.recentre_offset(near + [5.0, 0, 0]), np.zeros(3))  # within 10 sizes
    far = near * 0.2 + [5e5 + 0.3, 4.65e6 - 0.2, 0.1]
    offset = placement.recentre_offset(far)
    # a multiple of 0.25 (the extent is 0.4), then float32 (steps of 0.5 at 4.65e6)
    assert np.array_equal(offset, [500000.25, 4650000.0, 0.0])
    assert np.array_equal(offset.astype(np.float32).astype(np.float64), offset)
    assert np.abs(far - offset).max() < 0.5
    assert np.array_equal(placement.recentre_offset(np.zeros((0, 3))), np.zeros(3))


def test_float32_precision_note():
    bunny = pointio.read_points(BUNNY)
    assert placement.float32_precision_note(bunny) is None
    assert placement.float32_precision_note((bunny + [1e4, 0, 0]).astype(np.float32)) is None
    note = placement.float32_precision_note((bunny + [5e5, 4.65e6, 0]).astype(np.float32))
    assert note.startswith("the source's float32 coordinates have already lost precision")
    assert "float32 steps by 0.5" in note and "Re-import" in note
    assert placement.float32_precision_note(np.full((100, 3), 2.5, np.float32)) is None  # coincide
    assert "same one" in placement.float32_precision_note(np.full((100, 3), 1e9, np.float32))


def test_metric_frame():
    p, p_inv = placement.metric_frame(np.eye(4))
    assert np.array_equal(p, np.eye(3)) and np.array_equal(p_inv, np.eye(3))
    angle = 0.7
    rotation = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
    matrix = rotation @ np.diag([3.0, 1.0, 0.5])
    p, p_inv = placement.metric_frame(matrix)
    np.testing.assert_allclose(p, np.diag([3.0, 1.0, 0.5]), atol=1e-12)  # the source's own axes
    np.testing.assert_allclose(p @ p_inv, np.eye(3), atol=1e-12)
    x = np.random.default_rng(0).normal(size=(50, 3))
    np.testing.assert_allclose(np.linalg.norm(x @ matrix.T, axis=1), np.linalg.norm(x @ p.T, axis=1))
