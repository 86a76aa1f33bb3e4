"""The camera pipeline of §5: image files, centreline (5.1), stereo (5.2)-(5.5), arc length (5.23)-(5.24).

References are independent of the code under test: Pillow's own decoding and the BT.601 weights for the
luminance, numpy.polyfit for the quadratic fit, scipy.integrate.quad for the arc length, the literal
formula (5.5), and synthetic experiments whose true centrelines are known.
"""

import math
import sys

import jax
import numpy as np
import pytest
from PIL import Image
from scipy.integrate import quad

from hosejax import camera as cam
from hosejax.camera import CameraError

centreline_mod = sys.modules["hosejax.camera.centreline"]
synth_mod = sys.modules["hosejax.camera.synth"]


# ---------------------------------------------------------------------------------------------- images


def test_read_image_grey_8_and_16_bit(tmp_path, rng):
    a8 = rng.integers(0, 256, (7, 5), dtype=np.uint8)
    Image.fromarray(a8).save(tmp_path / "g8.png")
    a16 = rng.integers(0, 65536, (6, 9), dtype=np.uint16)
    a16[0, 0], a16[0, 1] = 0, 65535
    Image.fromarray(a16).save(tmp_path / "g16.png")
    for name, a in (("g8.png", a8), ("g16.png", a16)):
        got = cam.read_image(tmp_path / name)
        assert got.dtype == np.float64 and got.shape == a.shape
        np.testing.assert_array_equal(got, a.astype(np.float64))  # the file's own scale, as is


def test_read_image_colour_is_bt601_luminance(tmp_path, rng):
    rgb = rng.integers(0, 256, (8, 6, 3), dtype=np.uint8)
    rgb[0, 0], rgb[0, 1], rgb[0, 2] = (255, 0, 0), (0, 255, 0), (0, 0, 255)
    Image.fromarray(rgb).save(tmp_path / "c.png")
    got = cam.read_image(tmp_path / "c.png")
    r, g, b = (rgb[..., i].astype(np.float64) for i in range(3))
    np.testing.assert_allclose(got, 0.299 * r + 0.587 * g + 0.114 * b, rtol=1e-15, atol=0)
    assert got[0, 0] == pytest.approx(0.299 * 255, abs=1e-12)
    assert got[0, 1] == pytest.approx(0.587 * 255, abs=1e-12)
    assert got[0, 2] == pytest.approx(0.114 * 255, abs=1e-12)
    # RGBA (alpha ignored) and a palette image give the same luminance
    rgba = np.concatenate([rgb, rng.integers(0, 256, (8, 6, 1), dtype=np.uint8)], axis=2)
    Image.fromarray(rgba).save(tmp_path / "c_alpha.png")
    np.testing.assert_allclose(cam.read_image(tmp_path / "c_alpha.png"), got, rtol=1e-15)
    pal = Image.fromarray(rgb).quantize(colors=64)
    pal.save(tmp_path / "c_pal.png")
    pal_rgb = np.asarray(pal.convert("RGB"), dtype=np.float64)
    want = pal_rgb @ np.array([0.299, 0.587, 0.114])
    np.testing.assert_allclose(cam.read_image(tmp_path / "c_pal.png"), want, rtol=1e-14)


def test_read_image_jpeg_and_tiff(tmp_path, rng):
    grey = (np.add.outer(np.arange(16), np.arange(16)) * 7).astype(np.uint8)
    Image.fromarray(grey).save(tmp_path / "g.jpg", quality=100)
    assert np.abs(cam.read_image(tmp_path / "g.jpg") - grey).max() <= 3  # lossy, but close
    rgb = np.stack([grey, grey[::-1], grey.T], axis=2)
    Image.fromarray(rgb).save(tmp_path / "c.jpeg", quality=90)
    decoded = np.asarray(Image.open(tmp_path / "c.jpeg").convert("RGB"), dtype=np.float64)
    np.testing.assert_allclose(
        cam.read_image(tmp_path / "c.jpeg"), decoded @ np.array([0.299, 0.587, 0.114]), rtol=1e-14
    )
    a16 = rng.integers(0, 65536, (5, 4), dtype=np.uint16)
    Image.fromarray(a16).save(tmp_path / "g16.tif")
    np.testing.assert_array_equal(cam.read_image(tmp_path / "g16.tif"), a16)
    Image.fromarray(grey).save(tmp_path / "g8.tiff")
    np.testing.assert_array_equal(cam.read_image(tmp_path / "g8.tiff"), grey)
    Image.fromarray(rgb).save(tmp_path / "c.tif")
    r, g, b = (rgb[..., i].astype(np.float64) for i in range(3))
    np.testing.assert_allclose(
        cam.read_image(tmp_path / "c.tif"), 0.299 * r + 0.587 * g + 0.114 * b, rtol=1e-15
    )


def test_read_image_errors_name_the_file(tmp_path):
    bad = tmp_path / "notes.png"
    bad.write_text("not an image")
    with pytest.raises(CameraError, match="notes.png"):
        cam.read_image(bad)
    with pytest.raises(CameraError, match="missing.png.*no such file"):
        cam.read_image(tmp_path / "missing.png")
    with pytest.raises(CameraError, match="is a folder"):
        cam.read_image(tmp_path)
    noise = np.random.default_rng(0).integers(0, 256, (40, 40), dtype=np.uint8)
    Image.fromarray(noise).save(tmp_path / "full.png")
    data = (tmp_path / "full.png").read_bytes()
    (tmp_path / "cut.png").write_bytes(data[: len(data) // 2])  # truncated
    with pytest.raises(CameraError, match="cut.png"):
        cam.read_image(tmp_path / "cut.png")
    assert issubclass(CameraError, ValueError)


def test_list_frames_natural_order_and_errors(tmp_path):
    img = Image.fromarray(np.zeros((3, 4), np.uint8))
    for name in ("frame10.png", "frame2.png", "frame1.png", "Frame3.TIF", "frame9.jpg", "f.jpeg"):
        img.save(tmp_path / name)
    (tmp_path / "notes.txt").write_text("x")
    img.save(tmp_path / ".hidden.png")
    (tmp_path / "sub.png").mkdir()
    names = [p.name for p in cam.list_frames(tmp_path)]
    assert names == [
        "f.jpeg",
        "frame1.png",
        "frame2.png",
        "Frame3.TIF",
        "frame9.jpg",
        "frame10.png",
    ]
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(CameraError, match="no PNG, JPEG or TIFF files in .*empty"):
        cam.list_frames(empty)
    with pytest.raises(CameraError, match="nowhere.*no such folder"):
        cam.list_frames(tmp_path / "nowhere")
    with pytest.raises(CameraError, match="notes.txt.*not a folder"):
        cam.list_frames(tmp_path / "notes.txt")


def test_read_frames_stack_and_size_mismatch(tmp_path, rng):
    a = [rng.integers(0, 256, (6, 5), dtype=np.uint8) for _ in range(3)]
    for k, x in enumerate(a):
        Image.fromarray(x).save(tmp_path / f"frame{k + 1}.png")
    frames, paths = cam.read_frames(tmp_path)
    assert frames.shape == (3, 6, 5) and frames.dtype == np.float64
    np.testing.assert_array_equal(frames, np.stack(a))
    assert [p.name for p in paths] == ["frame1.png", "frame2.png", "frame3.png"]
    Image.fromarray(np.zeros((7, 5), np.uint8)).save(tmp_path / "frame20.png")
    with pytest.raises(CameraError, match=r"frame20.png.*5x7.*5x6.*frame1.png"):
        cam.read_frames(tmp_path)


# ------------------------------------------------------------------------------------------ centreline


def _cap_rows(centres, width=160, radius=7.0, bg=4.0, tube=100.0):
    """Rows whose bright part is exactly a parabola: bg + (tube-bg) max(0, 1 - ((c - c0)/R)^2)."""
    c = np.arange(width)[None, :]
    return bg + (tube - bg) * np.maximum(0.0, 1.0 - ((c - centres[:, None]) / radius) ** 2)


def test_centre_of_an_exact_parabola_is_exact(rng):
    cs = rng.uniform(20, 140, 300)
    c, m = cam.centreline(_cap_rows(cs), 30.0)
    assert np.all(np.asarray(m))
    np.testing.assert_allclose(np.asarray(c), cs, atol=1e-9, rtol=0)


def test_centre_of_the_rendered_cylinder_profile(rng):
    cs = 100.0 + np.linspace(0, 1, 201)  # every sub-pixel phase
    rows = synth_mod._draw(cs, 200, 6.0, 4.0, 100.0)
    thr = cam.auto_threshold(rows)
    assert 20 < thr < 80  # Otsu between the backdrop (4) and the tube (100)
    e0 = np.asarray(cam.centreline(rows, thr)[0]) - cs
    e2 = np.asarray(cam.centreline(rows, thr, refine=2)[0]) - cs
    assert np.abs(e0).max() < 0.1  # the thesis's fit: biased by the run's discrete ends
    assert np.abs(e2).max() < 0.02  # refit over a symmetric window
    gauss = 4.0 + 96.0 * np.exp(-0.5 * ((np.arange(200)[None, :] - cs[:, None]) / 3.0) ** 2)
    eg = np.asarray(cam.centreline(gauss, cam.auto_threshold(gauss), refine=2)[0]) - cs
    assert np.abs(eg).max() < 0.02
    # with camera noise of 3 grey levels
    noisy = rows + rng.normal(0, 3.0, rows.shape)
    for refine in (0, 1):
        c, m = cam.centreline(noisy, cam.auto_threshold(noisy), refine=refine)
        assert np.all(np.asarray(m))
        assert np.sqrt(np.mean((np.asarray(c) - cs) ** 2)) < 0.2


def test_rows_without_a_tube_are_nan_not_errors():
    W = 60
    c = np.arange(W, dtype=float)
    rows = np.full((6, W), 3.0)  # 0: blank
    rows[1, 30:32] = 100.0  # 1: a run of 2 < min_width
    rows[2, 20:30] = 60.0 + 3.0 * (c[20:30] - 24.5) ** 2 / 25  # 2: a valley above threshold, a > 0
    rows[3, 20:30] = 60.0 + 4.0 * (c[20:30] - 20)  # 3: a ramp: vertex outside the run
    rows[4] = _cap_rows(np.array([40.3]), width=W)[0]  # 4: a tube
    rows[5, 10:13] = 250.0  # 5: a hot spot (3 px) and a wider tube: the longest run wins
    rows[5] = np.maximum(rows[5], _cap_rows(np.array([41.7]), width=W)[0])
    centre, mask = cam.centreline(rows, 30.0)
    centre, mask = np.asarray(centre), np.asarray(mask)
    np.testing.assert_array_equal(mask, [False, False, False, False, True, True])
    assert np.all(np.isnan(centre[:4]))
    np.testing.assert_allclose(centre[4:], [40.3, 41.7], atol=1e-9)
    # a run of 2 counts with min_width 2? no: a parabola needs 3 points
    with pytest.raises(CameraError, match="min_width"):
        cam.centreline(rows, 30.0, min_width=2)


def test_check_tube_names_the_blank_frame(tmp_path):
    frames = np.stack([_cap_rows(np.full(50, 80.3)), np.full((50, 160), 4.0)])
    _, mask = cam.centreline(frames, 30.0)
    cam.check_tube(mask[:1], ["a.png"], 40)
    with pytest.raises(
        CameraError, match=r"frame .*b\.png: .*only 0 of 50 rows.*at least 40.*--threshold"
    ):
        cam.check_tube(mask, [tmp_path / "a.png", tmp_path / "b.png"], 40)


def _polyfit_reference(row, threshold, min_width=3):
    """The thesis's algorithm, the plain way: longest run above threshold, numpy.polyfit, vertex."""
    above = np.concatenate([[False], row > threshold, [False]])
    d = np.diff(above.astype(int))
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)  # [start, end)
    if starts.size == 0:
        return np.nan
    k = int(np.argmax(ends - starts))
    s0, s1 = starts[k], ends[k]
    if s1 - s0 < min_width:
        return np.nan
    cols = np.arange(s0, s1, dtype=float)
    a, b, _ = np.polyfit(cols, row[s0:s1], 2)
    v = -b / (2 * a)
    return v if (a < 0 and s0 <= v <= s1 - 1) else np.nan


def test_vertex_matches_numpy_polyfit(rng):
    n, W = 400, 128
    c = np.arange(W)
    centre = rng.uniform(10, 118, n)
    width = rng.uniform(2.0, 15.0, n)
    rows = 5.0 + 90.0 * np.exp(-0.5 * ((c[None, :] - centre[:, None]) / width[:, None]) ** 4)
    rows += rng.normal(0, 6.0, rows.shape)
    rows[::7] += 80.0 * (rng.uniform(size=(rows[::7].shape)) > 0.97)  # hot pixels, extra runs
    ours, mask = cam.centreline(rows, 40.0)
    ours, mask = np.asarray(ours), np.asarray(mask)
    ref = np.array([_polyfit_reference(r, 40.0) for r in rows])
    np.testing.assert_array_equal(mask, np.isfinite(ref))
    assert mask.mean() > 0.8
    np.testing.assert_allclose(ours[mask], ref[mask], atol=1e-9, rtol=0)


def test_centreline_compiles_once_per_shape(rng):
    cache = centreline_mod._rows_centre
    a, b = rng.uniform(0, 10, (2, 3, 37, 41))
    cam.centreline(a, 5.0)
    before = cache._cache_size()
    cam.centreline(b, 7.0)  # other frames and threshold, same shape
    assert cache._cache_size() == before


# ---------------------------------------------------------------------------------------------- stereo


@pytest.mark.parametrize("angle", [30.0, 45.0, 17.5, 75.0])
def test_to_xyz_inverts_the_projection(angle, rng):
    x, y = rng.normal(0, 20, (2, 50))
    xr, wl = cam.project(x, y, angle)
    t = math.radians(angle)
    np.testing.assert_allclose(wl, x * math.cos(t) - y * math.sin(t), rtol=1e-15)
    gx, gy = cam.to_xyz(xr, wl, angle)
    np.testing.assert_array_equal(gx, x)
    np.testing.assert_allclose(gy, y, atol=1e-12 * 20, rtol=0)


def test_to_xyz_is_5_5_at_30_degrees_and_propagates_nan(rng):
    xd, wd = rng.normal(0, 10, (2, 40))
    xd[3], wd[5] = np.nan, np.nan
    x, y = cam.to_xyz(xd, wd)
    want = math.sqrt(3.0) * xd - 2.0 * wd  # (5.5): y_d = sqrt(3) x_d - 2 w_d
    np.testing.assert_allclose(y, want, rtol=1e-13, atol=1e-13)
    assert np.isnan(y[3]) and np.isnan(y[5]) and np.isnan(x[3]) and np.isfinite(x[5])


def test_rest_corrected():
    centre = np.array([[10.0, 11.0, np.nan], [9.0, 12.5, 13.0]])
    mask = np.isfinite(centre)
    rest, rmask = np.array([10.0, np.nan, 10.5]), np.array([True, False, True])
    d, ok = cam.rest_corrected(centre, mask, rest, rmask)
    np.testing.assert_array_equal(ok, [[True, False, False], [True, False, True]])
    np.testing.assert_array_equal(np.asarray(d)[np.asarray(ok)], [0.0, -1.0, 2.5])
    assert np.all(np.isnan(np.asarray(d)[~np.asarray(ok)]))


# ------------------------------------------------------------------------------------------ arc length


def test_resample_straight_line_equal_z_steps():
    H, n = 101, 26
    x = np.zeros((2, H))
    y = np.zeros((2, H))
    mask = np.ones((2, H), bool)
    mask[1, 81:] = False  # frame 1 ends at row 80: the common step comes from it
    xyz, valid = cam.resample(x, y, mask, n)
    assert np.all(np.asarray(valid))
    np.testing.assert_allclose(
        np.asarray(xyz)[..., 2], np.tile(np.arange(n) * 80.0 / (n - 1), (2, 1))
    )
    np.testing.assert_array_equal(np.asarray(xyz)[..., :2], 0.0)
    # an explicit step: points past each frame's end are NaN and invalid
    xyz, valid = cam.resample(x, y, mask, n, step=5.0)
    valid = np.asarray(valid)
    np.testing.assert_array_equal(valid.sum(axis=1), [21, 17])  # 0..100 and 0..80 in steps of 5
    assert np.all(np.isnan(np.asarray(xyz)[~valid]))
    np.testing.assert_allclose(np.asarray(xyz)[0, :21, 2], 5.0 * np.arange(21))


def _curve(z, L=300.0, A=25.0, B=12.0):
    return A * np.sin(np.pi * z / (2 * L)), B * np.sin(3 * np.pi * z / (2 * L))


def _speed(z, L=300.0, A=25.0, B=12.0):
    xp = A * np.pi / (2 * L) * np.cos(np.pi * z / (2 * L))
    yp = 3 * B * np.pi / (2 * L) * np.cos(3 * np.pi * z / (2 * L))
    return math.sqrt(1.0 + xp * xp + yp * yp)


def test_arc_length_against_quadrature():
    H = 301
    z = np.arange(H, dtype=float)
    x, y = _curve(z)
    mask = np.ones(H, bool)
    mask[[17, 18, 140]] = False  # gaps are bridged linearly
    L, total = cam.arc_length(x[None], y[None], mask[None])
    ref = np.array([quad(_speed, 0.0, s, epsabs=1e-12)[0] for s in z[::25]])
    np.testing.assert_allclose(np.asarray(L)[0, ::25], ref, rtol=1e-3)
    assert float(total[0]) == pytest.approx(quad(_speed, 0, 300)[0], rel=1e-3)
    # the inverse (5.24): the point k lies at arc length k * step
    n = 31
    xyz, valid = cam.resample(x[None], y[None], mask[None], n)
    assert np.all(np.asarray(valid))
    step = float(total[0]) / (n - 1)
    for k in (1, 10, 29, 30):
        zk = float(xyz[0, k, 2])
        assert quad(_speed, 0.0, zk, epsabs=1e-12)[0] == pytest.approx(k * step, rel=1e-3)
        np.testing.assert_allclose(np.asarray(xyz[0, k, :2]), _curve(zk), atol=0.05)


def test_material_points_are_rotation_invariant():
    H, F = 301, 8
    z = np.arange(H, dtype=float)
    x0, y0 = _curve(z)
    phis = np.linspace(0, 2 * np.pi, F, endpoint=False)
    q = (x0 + 1j * y0)[None, :] * np.exp(1j * phis)[:, None]  # rigid rotation about the vertical
    mask = np.ones((F, H), bool)
    xyz, valid = cam.resample(q.real, q.imag, mask, 40)
    xyz = np.asarray(xyz)
    assert np.all(np.asarray(valid))
    np.testing.assert_allclose(xyz[..., 2], np.tile(xyz[0, :, 2], (F, 1)), atol=1e-9)
    pts = (xyz[0, :, 0] + 1j * xyz[0, :, 1])[None, :] * np.exp(1j * phis)[:, None]
    np.testing.assert_allclose(xyz[..., 0], pts.real, atol=1e-9)
    np.testing.assert_allclose(xyz[..., 1], pts.imag, atol=1e-9)


# ------------------------------------------------------------------------------- synthetic experiments


@pytest.mark.parametrize("nodes", [1, 2, 3])
def test_rigid_rotation_shapes(nodes):
    tr = cam.rigid_rotation(n_frames=5, nodes=nodes, amplitude=10.0, length_px=201, omega=0.7)
    r = tr["r"][tr["tube_rows"]]
    assert r[0] == 0.0 and abs(r[-1]) == pytest.approx(10.0)
    sign_changes = np.count_nonzero(np.diff(np.sign(r[1:])) != 0)
    assert sign_changes == nodes - 1  # the nodes below the fixed top
    q = tr["x"] + 1j * tr["y"]
    tube = tr["tube_rows"]
    np.testing.assert_allclose(np.abs(q[:, tube]), np.abs(np.tile(r, (5, 1))), atol=1e-12)
    np.testing.assert_allclose(q[3, tube], q[0, tube] * np.exp(1j * 0.7 * 3.0), atol=1e-12)
    assert np.all(np.isnan(tr["x"][:, ~tube])) and tr["x"].shape == (5, tr["z"].size)


def test_write_experiment_is_all_or_nothing(tmp_path):
    tr = cam.rigid_rotation(n_frames=3, length_px=40)
    rd = cam.render(tr["x"], tr["y"], width=64, radius_px=4.0, bits=16, tube=40000.0, noise=3.0)
    out = tmp_path / "exp"
    paths = cam.write_experiment(out, rd, tr)
    assert [p.name for p in paths["left"]] == ["frame_0000.png", "frame_0001.png", "frame_0002.png"]
    frames, _ = cam.read_frames(out / "right")
    np.testing.assert_array_equal(frames, rd["right"])  # 16-bit, exactly
    np.testing.assert_array_equal(cam.read_image(paths["rest_left"]), rd["rest_left"])
    truth = np.load(paths["truth"])
    np.testing.assert_array_equal(truth["x"], tr["x"])
    assert float(truth["angle"]) == 30.0 and int(truth["nodes"]) == 1
    with pytest.raises(CameraError, match="not empty"):
        cam.write_experiment(out, rd, tr)
    rd8 = cam.render(tr["x"], tr["y"], width=64, radius_px=4.0)
    cam.write_experiment(out, rd8, tr, fmt="tif", overwrite=True)
    assert sorted(p.name for p in out.iterdir()) == [
        "left",
        "rest_left.tif",
        "rest_right.tif",
        "right",
        "truth.npz",
    ]
    broken = dict(rd8, right=rd8["right"][:1])  # fails half-way through the right camera
    with pytest.raises(IndexError):
        cam.write_experiment(tmp_path / "half", broken, tr)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["exp"]  # nothing half-written left


def test_round_trip_from_png_files_to_3d(tmp_path):
    tr = cam.rigid_rotation(n_frames=12, nodes=2, amplitude=20.0, length_px=300, omega=0.5)
    rd = cam.render(tr["x"], tr["y"], angle_deg=30.0, noise=2.0, tilt_deg=0.5, seed=3)
    cam.write_experiment(tmp_path / "exp", rd, tr)
    (left, lp), (right, rp) = (cam.read_frames(tmp_path / "exp" / c) for c in ("left", "right"))
    rest_l = cam.read_image(tmp_path / "exp" / "rest_left.png")
    rest_r = cam.read_image(tmp_path / "exp" / "rest_right.png")
    thr = cam.auto_threshold(np.concatenate([left, right]))
    out = {}
    for name, frames, rest, paths in (("l", left, rest_l, lp), ("r", right, rest_r, rp)):
        c, m = cam.centreline(frames, thr)
        cam.check_tube(m, paths, 250)
        c0, m0 = cam.centreline(rest, thr)
        out[name] = cam.rest_corrected(c, m, c0, m0)
    x, y = cam.to_xyz(out["r"][0], out["l"][0], 30.0)
    ok = np.asarray(out["r"][1] & out["l"][1])
    tube = np.broadcast_to(tr["tube_rows"], ok.shape)
    assert np.all(ok[tube]) and not np.any(ok[~tube])  # the tube, in every row, and nothing below
    err = np.hypot(np.asarray(x)[tube] - tr["x"][tube], np.asarray(y)[tube] - tr["y"][tube])
    assert np.sqrt(np.mean(err**2)) < 0.5
    # and on to material points: the rigid rotation keeps every point's height and radius
    tube_mask = np.broadcast_to(tr["tube_rows"], tr["x"].shape)
    truth_pts = np.asarray(cam.resample(tr["x"], tr["y"], tube_mask, 30)[0])
    spread = {}
    for smooth in (0.0, 2.0):
        xyz, valid = cam.resample(x, y, ok, 30, smooth=smooth)
        xyz = np.asarray(xyz)
        assert np.all(np.asarray(valid))
        spread[smooth] = np.std(xyz[..., 2], axis=0).max()
        rad = np.hypot(xyz[..., 0], xyz[..., 1])
        want = np.abs(np.interp(xyz[..., 2], tr["z"][tr["tube_rows"]], tr["r"][tr["tube_rows"]]))
        assert np.sqrt(np.mean((rad - want) ** 2)) < 0.5
    # noise lengthens the measured arc length and makes it fluctuate: smoothing removes most of it
    assert spread[0.0] < 2.5 and spread[2.0] < 0.2
    np.testing.assert_allclose(xyz[..., 2], truth_pts[..., 2], atol=0.5)


def test_jax_arrays_are_float64():
    c, _ = cam.centreline(np.full((4, 9), 3.0), 1.0)
    assert c.dtype == np.float64 and isinstance(c, jax.Array)
